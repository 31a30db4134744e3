# sd::optim: the Ceres problems of the cage fit (costs with analytic Jacobians, regularisers).
# The only module that includes Ceres, and only in its sources (src/costs.h, private; the tests
# of the costs include it from there).
add_library(sd_optim
  src/arap.cpp
  src/silhouette_fit.cpp
  src/silhouette_cost.cpp
  src/cage_fit.cpp
  src/boundary.cpp
)
add_library(sd::optim ALIAS sd_optim)
target_include_directories(sd_optim PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
set_target_properties(sd_optim PROPERTIES EXPORT_NAME optim)
target_link_libraries(sd_optim PUBLIC sd::splat sd::core Ceres::ceres)

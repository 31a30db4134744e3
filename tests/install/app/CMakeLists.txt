# A separate project that links the installed toolkit, as a user's would (tests/install/check.cmake
# installs the build, configures this against it and runs it).
cmake_minimum_required(VERSION 3.25)
project(splatdeform_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(splatdeform 0.1 REQUIRED)
add_executable(app main.cpp)
target_link_libraries(app PRIVATE sd::splat)

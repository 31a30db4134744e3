#pragma once
/// \file Pushing cage faces off the input they touch ([seed-cage] §3.1.4), with exact contact tests.
#include <sd/core/mesh/mesh.h>

#include <cstddef>

namespace sd {

/// Push-out post-treatment ([seed-cage] §3.1.4) driven by exact tests: while some cage faces meet the
/// input, move their vertices outward along the faces' normals by `distance`, at most `rounds`
/// times. Returns the number of face pushes made.
std::size_t push_out_meeting_faces(Mesh& cage, const Mesh& input, double distance, int rounds = 8);

}  // namespace sd

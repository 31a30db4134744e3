#pragma once
// Refusing, before any work, images that would not fit in the memory available.
#include <sd/core/memory.h>
#include <sd/splat/camera.h>

#include <string>
#include <vector>

namespace sd::tools {

using sd::available_memory_bytes;  // sd/core/memory.h

/// Refuses, before any rendering, a camera whose image would need more memory than is available
/// (about `bytes_per_pixel` per pixel for the render buffers and the image): one line naming
/// `what` (the camera file, or "--width/--height"), the camera, the size and both amounts.
void check_image_memory(const std::vector<Camera>& cameras, const std::string& what, double bytes_per_pixel = 64);

}  // namespace sd::tools

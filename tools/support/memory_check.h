#pragma once
// Refusing, before any work, images that would not fit in the memory available.
#include <sd/splat/camera.h>

#include <string>
#include <vector>

namespace sd::tools {

/// Memory that can be allocated without swapping (MemAvailable of /proc/meminfo, else the
/// physical memory), in bytes.
double available_memory_bytes();

/// Refuses, before any rendering, a camera whose image would need more memory than is available
/// (about `bytes_per_pixel` per pixel for the render buffers and the image): one line naming
/// `what` (the camera file, or "--width/--height"), the camera, the size and both amounts.
void check_image_memory(const std::vector<Camera>& cameras, const std::string& what, double bytes_per_pixel = 64);

}  // namespace sd::tools

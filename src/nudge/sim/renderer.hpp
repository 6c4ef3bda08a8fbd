#pragma once
// Headless MuJoCo rendering through OSMesa (internal to the sim layer). One OSMesa context per
// process, one mjrContext per model. Colour, metric depth and per-geom segmentation.

#include <memory>
#include <opencv2/core/mat.hpp>

struct mjModel_;
struct mjData_;

namespace nudge::sim {

class Renderer {
 public:
  /// Creates the GL context on first use and uploads the model's meshes and textures.
  explicit Renderer(const mjModel_* model);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// Renders fixed camera `camera_id`: colour (BGR 8-bit, top row first) and/or depth along the
  /// optical axis [m] (0 where nothing was hit). Either output may be null.
  void render(const mjData_* data, int camera_id, cv::Mat* color_bgr, cv::Mat* depth_m);
  /// Renders geom ids: CV_32SC1, the MuJoCo geom id per pixel or -1.
  cv::Mat renderGeomIds(const mjData_* data, int camera_id);

  int width() const;
  int height() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace nudge::sim

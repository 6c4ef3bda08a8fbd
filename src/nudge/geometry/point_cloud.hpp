#pragma once
// Point clouds of the geometry layer: a structure-of-arrays PointCloud in the world frame W and an
// OrganizedCloud that keeps the image grid of the RGB-D frame it came from (ARCHITECTURE.md, data
// flow: "PointCloud (organized, world frame W, colour, normals)"; thesis §3.1.5).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "nudge/core/camera_model.hpp"
#include "nudge/core/rgbd_frame.hpp"

namespace nudge {

/// 8-bit RGB colour of a point (R, G, B order; note RgbdFrame::color is BGR).
using Rgb8 = Eigen::Matrix<std::uint8_t, 3, 1>;

/// A set of 3-D points, stored as parallel arrays (small_gicp's layout, STYLE.md §9).
///
/// Invariant (checked by validate()): `points_W`, `colors` and `pixels` always have the same
/// length; `normals_W` is either empty (no normals) or of that length too. A zero normal marks a
/// point whose normal could not be estimated. `pixels` holds the full-resolution pixel (u, v) a
/// point was seen at, or (-1, -1) for points that do not come from an image.
struct PointCloud {
  std::vector<Eigen::Vector3f> points_W;   ///< positions in the world frame W [m]
  std::vector<Eigen::Vector3f> normals_W;  ///< unit normals in W, zero = unknown; may be empty
  std::vector<Rgb8> colors;                ///< RGB colour per point
  std::vector<Eigen::Vector2i> pixels;     ///< source pixel (u, v), (-1, -1) if unorganized

  /// The pixel value of a point without a source pixel.
  static Eigen::Vector2i noPixel() { return {-1, -1}; }

  std::size_t size() const { return points_W.size(); }     ///< number of points
  bool empty() const { return points_W.empty(); }          ///< no points
  bool hasNormals() const { return !normals_W.empty(); }   ///< normals_W is filled

  /// Reserves capacity in every array (normals only if the cloud already has or is to get them).
  void reserve(std::size_t n, bool with_normals = false);
  /// Removes all points (and normals).
  void clear();

  /// Appends a point without a normal. Throws nudge::Error if the cloud has normals (it would
  /// break the invariant); use the overload with a normal then.
  void push_back(const Eigen::Vector3f& p_W, const Rgb8& rgb = Rgb8::Zero(),
                 const Eigen::Vector2i& pixel = noPixel());
  /// Appends a point with a normal (all four arguments required, so that a brace list cannot be
  /// mistaken for the other overload). Throws nudge::Error if the cloud has points but no normals.
  void push_back(const Eigen::Vector3f& p_W, const Eigen::Vector3f& n_W, const Rgb8& rgb,
                 const Eigen::Vector2i& pixel);

  /// The points at `indices` (in that order, repeats allowed) with all their attributes.
  /// Throws nudge::Error naming the first index outside [0, size()).
  PointCloud subset(std::span<const int> indices) const;

  /// The cloud with every point and normal mapped by X_NW (into a new frame N; the field names
  /// keep the suffix _W, the caller knows the frame).
  PointCloud transformed(const Eigen::Isometry3d& X_NW) const;

  /// A cloud of bare points (black, no pixel, no normals).
  static PointCloud fromPoints(std::vector<Eigen::Vector3f> points_W);

  /// Empty string if the arrays satisfy the invariant, otherwise what is wrong.
  std::string validate() const;
};

/// Options of makeOrganizedCloud().
struct CloudConfig {
  /// Keep every pixel_stride-th pixel in u and v. 1 keeps all (307 200 points at 640x480); 2 is
  /// the usual choice for RANSAC over a whole scene (4x fewer points, still ~4 mm spacing at 1 m).
  int pixel_stride = 1;
  /// Depths below this are dropped [m]: nothing in the scene is nearer to the head camera, and
  /// 0.1 m still keeps the hand when it comes close during grasping (§5).
  double min_depth_m = 0.1;
  /// Depths beyond this are dropped [m]: Kinect-class depth noise grows with z^2 and exceeds
  /// ~2 cm beyond 4 m, too coarse for table-top objects.
  double max_depth_m = 4.0;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// The valid pixels of an RGB-D frame as a PointCloud in W, plus the image grid that says which
/// point lies at which pixel. Grid cell (col, row) is the full-resolution pixel
/// (col * stride, row * stride).
struct OrganizedCloud {
  int width = 0;   ///< grid columns = ceil(camera.width / stride)
  int height = 0;  ///< grid rows = ceil(camera.height / stride)
  int stride = 1;  ///< pixel stride of the grid [px]
  /// width * height entries, row-major: index into `cloud`, or -1 where the depth is invalid or
  /// outside the configured range. Valid cells are numbered in row-major order.
  std::vector<int> index;
  PointCloud cloud;  ///< the valid cells' points in W, with colour and source pixel
  CameraModel camera;  ///< full-resolution intrinsics of the source frame
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();  ///< pose of the source camera

  /// Index at grid cell (col, row); the caller keeps col < width and row < height (unchecked).
  int at(int col, int row) const { return index[static_cast<std::size_t>(row) * width + col]; }
  /// Index at full-resolution pixel (u, v); -1 if outside the image, not on the grid, or invalid.
  int atPixel(int u, int v) const;
  /// Calls f(j) for the index j of every valid cell of the 8 grid neighbours of cloud point i
  /// (row by row, top left first): the links of a growth along the surface.
  template <typename F>
  void forEachGridNeighbour(int i, F&& f) const {
    const Eigen::Vector2i& px = cloud.pixels[static_cast<std::size_t>(i)];
    const int col = px.x() / stride, row = px.y() / stride;
    for (int dr = -1; dr <= 1; ++dr)
      for (int dc = -1; dc <= 1; ++dc) {
        const int c = col + dc, r = row + dr;
        if ((dr == 0 && dc == 0) || c < 0 || r < 0 || c >= width || r >= height) continue;
        const int j = at(c, r);
        if (j >= 0) f(j);
      }
  }
  /// Optical centre of the camera in W [m].
  Eigen::Vector3d cameraOrigin_W() const { return X_WC.translation(); }
};

/// Back-projects every valid pixel (depth in [min_depth_m, max_depth_m], on the stride grid) of
/// `frame` with its intrinsics and maps it into W with frame.X_WC. Colours are converted from BGR
/// to RGB. Throws nudge::Error if the frame or the config is invalid.
OrganizedCloud makeOrganizedCloud(const RgbdFrame& frame, const CloudConfig& config = {});

}  // namespace nudge

#include "nudge/recognition/object_model.hpp"

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <limits>
#include <sstream>
#include <utility>

#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/core/pose.hpp"
#include "nudge/geometry/point_cloud_io.hpp"

namespace nudge {
namespace {

namespace fs = std::filesystem;

constexpr const char* kFormat = "nudge object model";
constexpr int kVersion = 1;
/// More views than this in a model.json is a broken file, not a model: a segmentation episode
/// has at most 20 pushes (the CLI's limit), and the bound keeps a lying count from reading on.
constexpr int kMaxViews = 1000;

std::string viewFileName(int k) {
  char name[32];
  std::snprintf(name, sizeof name, "view_%02d.ply", k);
  return name;
}

/// The rotation block is orthonormal within 1e-4 (fromRowMajor's tolerance) and the last row is
/// 0 0 0 1.
bool isRigid(const Eigen::Isometry3d& X) {
  if (!X.matrix().allFinite()) return false;
  const Eigen::Matrix3d R = X.linear();
  return (R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-4 &&
         R.determinant() > 0 && X.matrix().row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1));
}

Json poseJson(const Eigen::Isometry3d& X) {
  const std::array<double, 16> m = toRowMajor(X);
  return Json(std::vector<double>(m.begin(), m.end()));
}

/// A 16-number row-major rigid transform at j[key].
Eigen::Isometry3d readPose(const Json& j, const char* key, const fs::path& file,
                           const std::string& where) {
  NUDGE_CHECK(j.contains(key), file.string(), ": ", where, ": missing field '", key, "'");
  const Json& a = j.at(key);
  NUDGE_CHECK(a.is_array() && a.size() == 16, file.string(), ": ", where, ": field '", key,
              "' must be an array of 16 numbers");
  std::array<double, 16> m{};
  for (std::size_t i = 0; i < 16; ++i) {
    NUDGE_CHECK(a[i].is_number(), file.string(), ": ", where, ": ", key, "[", i,
                "] must be a number, not ", a[i].type_name());
    m[i] = a[i].get<double>();
  }
  const std::string what = file.string() + ": " + where + ": " + key;
  return fromRowMajor(m, what.c_str());
}

int readInt(const Json& j, const char* key, const fs::path& file, const std::string& where) {
  NUDGE_CHECK(j.contains(key), file.string(), ": ", where, ": missing field '", key, "'");
  const Json& v = j.at(key);
  NUDGE_CHECK(v.is_number_integer(), file.string(), ": ", where, ": field '", key,
              "' must be an integer, not ", v.type_name());
  NUDGE_CHECK(!v.is_number_unsigned() || v.get<std::uint64_t>() <=
                  static_cast<std::uint64_t>(std::numeric_limits<int>::max()),
              file.string(), ": ", where, ": field '", key, "' is out of range");
  NUDGE_CHECK(v.is_number_unsigned() || std::in_range<int>(v.get<std::int64_t>()), file.string(),
              ": ", where, ": field '", key, "' is out of range");
  return static_cast<int>(v.get<std::int64_t>());
}

}  // namespace

std::string ObjectModel::validate() const {
  std::ostringstream e;
  for (std::size_t k = 0; k < views.size() && e.tellp() == 0; ++k) {
    const ObjectView& v = views[k];
    if (std::string s = v.points_W.validate(); !s.empty())
      e << "view " << k << ": " << s;
    else if (v.points_W.empty())
      e << "view " << k << ": no points";
    else if (std::string c = v.camera.validate(); !c.empty())
      e << "view " << k << ": camera: " << c;
    else if (!isRigid(v.X_WC))
      e << "view " << k << ": X_WC is not a rigid transform";
    else if (!isRigid(v.X_MV))
      e << "view " << k << ": X_MV is not a rigid transform";
    else
      for (std::size_t i = 0; i < v.points_W.size(); ++i)
        if (!v.points_W.points_W[i].allFinite()) {
          e << "view " << k << ": point " << i << " is not finite";
          break;
        }
  }
  return e.str();
}

ObjectModel buildObjectModel(const std::string& name, const std::vector<SegmentationView>& inputs,
                             int min_points) {
  NUDGE_CHECK(min_points >= 3, "buildObjectModel: min_points = ", min_points, " must be >= 3");
  ObjectModel model;
  model.name = name;
  const SegmentationView* first = nullptr;
  for (const SegmentationView& in : inputs) {
    if (static_cast<int>(in.confirmed_W.size()) < min_points) continue;
    ObjectView v;
    v.points_W = in.confirmed_W;
    v.camera = in.camera;
    v.X_WC = in.X_WC;
    v.push = in.push;
    v.hypothesis_id = in.hypothesis_id;
    if (!first) first = &in;
    // View k's points at view 0's place: back to the first sighting, then forward to view 0.
    v.transform_known = in.hypothesis_id == first->hypothesis_id;
    v.X_MV = v.transform_known ? first->X_now_first * in.X_now_first.inverse()
                               : Eigen::Isometry3d::Identity();
    model.views.push_back(std::move(v));
  }
  return model;
}

void writeObjectModel(const fs::path& dir, const ObjectModel& model) {
  const std::string err = model.validate();
  NUDGE_CHECK(err.empty(), "writeObjectModel ", dir.string(), ": ", err);
  ensureWritableDir(dir);
  Json views = Json::array();
  for (std::size_t k = 0; k < model.views.size(); ++k) {
    const ObjectView& v = model.views[k];
    const std::string file = viewFileName(static_cast<int>(k));
    writePointCloudPly(dir / file, v.points_W);
    views.push_back({{"file", file},
                     {"push", v.push},
                     {"num_points", v.points_W.size()},
                     {"hypothesis_id", v.hypothesis_id},
                     {"transform_known", v.transform_known},
                     {"X_MV", poseJson(v.X_MV)},
                     {"X_WC", poseJson(v.X_WC)},
                     {"camera",
                      {{"width", v.camera.width},
                       {"height", v.camera.height},
                       {"fx", v.camera.fx},
                       {"fy", v.camera.fy},
                       {"cx", v.camera.cx},
                       {"cy", v.camera.cy}}}});
  }
  // Stale views of an earlier, larger model would confuse a user browsing the directory.
  for (int k = static_cast<int>(model.views.size());; ++k) {
    const fs::path stale = dir / viewFileName(k);
    if (!fs::exists(stale)) break;
    fs::remove(stale);
  }
  writeJsonFile(dir / "model.json", Json{{"format", kFormat},
                                         {"version", kVersion},
                                         {"name", model.name},
                                         {"num_views", model.views.size()},
                                         {"frames",
                                          "points in W of the learning scene; X_MV maps "
                                          "a view to view 0 (the model frame M)"},
                                         {"views", views}});
}

ObjectModel readObjectModel(const fs::path& dir) {
  NUDGE_CHECK(fs::is_directory(dir), dir.string(), ": model directory not found");
  const fs::path file = dir / "model.json";
  const Json j = readJsonFile(file);
  NUDGE_CHECK(j.is_object(), file.string(), ": expected a JSON object");
  const std::string format = jsonField<std::string>(j, "format", file);
  NUDGE_CHECK(format == kFormat, file.string(), ": field 'format' is '", format, "', expected '",
              kFormat, "'");
  const int version = jsonField<int>(j, "version", file);
  NUDGE_CHECK(version == kVersion, file.string(), ": version ", version,
              " is not supported (expected ", kVersion, ")");
  ObjectModel model;
  model.name = jsonField<std::string>(j, "name", file);
  const int num_views = jsonField<int>(j, "num_views", file);
  NUDGE_CHECK(num_views >= 1 && num_views <= kMaxViews, file.string(), ": num_views = ", num_views,
              " must be in [1, ", kMaxViews, "]");
  NUDGE_CHECK(j.contains("views") && j.at("views").is_array(), file.string(),
              ": field 'views' must be an array");
  const Json& views = j.at("views");
  NUDGE_CHECK(static_cast<int>(views.size()) == num_views, file.string(),
              ": num_views = ", num_views, " but 'views' holds ", views.size());
  for (int k = 0; k < num_views; ++k) {
    const Json& jv = views[k];
    const std::string where = "views[" + std::to_string(k) + "]";
    NUDGE_CHECK(jv.is_object(), file.string(), ": ", where, " must be an object");
    ObjectView v;
    NUDGE_CHECK(jv.contains("file") && jv.at("file").is_string(), file.string(), ": ", where,
                ": field 'file' must be a string");
    const fs::path ply_name = jv.at("file").get<std::string>();
    // A view file lives in the model directory: no absolute paths, no "..".
    NUDGE_CHECK(ply_name.has_filename() && ply_name == ply_name.filename(), file.string(), ": ",
                where, ": file '", ply_name.string(), "' must be a plain file name");
    const fs::path ply = dir / ply_name;
    NUDGE_CHECK(fs::is_regular_file(ply), file.string(), ": ", where, ": view file ", ply.string(),
                " not found");
    v.points_W = readPointCloudPly(ply);
    const int num_points = readInt(jv, "num_points", file, where);
    NUDGE_CHECK(num_points == static_cast<int>(v.points_W.size()), file.string(), ": ", where,
                ": num_points = ", num_points, " but ", ply.string(), " holds ", v.points_W.size());
    NUDGE_CHECK(num_points > 0, file.string(), ": ", where, ": view has no points");
    v.push = readInt(jv, "push", file, where);
    v.hypothesis_id = readInt(jv, "hypothesis_id", file, where);
    NUDGE_CHECK(jv.contains("transform_known") && jv.at("transform_known").is_boolean(),
                file.string(), ": ", where, ": field 'transform_known' must be true or false");
    v.transform_known = jv.at("transform_known").get<bool>();
    v.X_MV = readPose(jv, "X_MV", file, where);
    v.X_WC = readPose(jv, "X_WC", file, where);
    NUDGE_CHECK(jv.contains("camera") && jv.at("camera").is_object(), file.string(), ": ", where,
                ": field 'camera' must be an object");
    const Json& c = jv.at("camera");
    v.camera.width = readInt(c, "width", file, where + ".camera");
    v.camera.height = readInt(c, "height", file, where + ".camera");
    v.camera.fx = jsonNumber(c, "fx", file);
    v.camera.fy = jsonNumber(c, "fy", file);
    v.camera.cx = jsonNumber(c, "cx", file);
    v.camera.cy = jsonNumber(c, "cy", file);
    const std::string cam_err = v.camera.validate();
    NUDGE_CHECK(cam_err.empty(), file.string(), ": ", where, ".camera: ", cam_err);
    model.views.push_back(std::move(v));
  }
  const std::string err = model.validate();
  NUDGE_CHECK(err.empty(), file.string(), ": ", err);
  return model;
}

}  // namespace nudge

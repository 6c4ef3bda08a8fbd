#include "nudge/sim/renderer.hpp"

#include <GL/osmesa.h>
#include <mujoco/mujoco.h>

#include <opencv2/core.hpp>
#include <vector>

#include "nudge/core/check.hpp"

namespace nudge::sim {

namespace {

// The process-wide OSMesa context. MuJoCo loads its GL functions through OSMesaGetProcAddress
// when no other context is current, so rendering works without any display.
struct GlContext {
  OSMesaContext ctx = nullptr;
  std::vector<unsigned char> buffer;
  GlContext() {
    ctx = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, nullptr);
    NUDGE_CHECK(ctx != nullptr, "OSMesa: cannot create an offscreen GL context");
    // A 64x64 window-system buffer suffices: MuJoCo renders into its own offscreen framebuffer.
    buffer.resize(64 * 64 * 4);
    NUDGE_CHECK(OSMesaMakeCurrent(ctx, buffer.data(), GL_UNSIGNED_BYTE, 64, 64),
                "OSMesa: cannot make the GL context current");
  }
  ~GlContext() {
    if (ctx) OSMesaDestroyContext(ctx);
  }
};

GlContext& glContext() {
  static GlContext context;
  return context;
}

}  // namespace

struct Renderer::Impl {
  const mjModel* m = nullptr;
  mjvScene scn;
  mjvOption opt;
  mjvCamera cam;
  mjrContext con;
  int w = 0, h = 0;
  std::vector<unsigned char> rgb;
  std::vector<float> depth;
};

Renderer::Renderer(const mjModel_* model) : impl_(std::make_unique<Impl>()) {
  glContext();
  Impl& r = *impl_;
  r.m = model;
  mjv_defaultScene(&r.scn);
  mjv_defaultOption(&r.opt);
  mjv_defaultCamera(&r.cam);
  mjr_defaultContext(&r.con);
  // Groups 0-2 are visual; collision geoms live in group 3 and are never drawn.
  for (int g = 0; g < mjNGROUP; ++g) r.opt.geomgroup[g] = g < 3 ? 1 : 0;
  mjv_makeScene(model, &r.scn, 4000);
  mjr_makeContext(model, &r.con, mjFONTSCALE_100);
  mjr_setBuffer(mjFB_OFFSCREEN, &r.con);
  NUDGE_CHECK(r.con.currentBuffer == mjFB_OFFSCREEN, "MuJoCo: offscreen rendering not supported");
  r.w = r.con.offWidth;
  r.h = r.con.offHeight;
  r.rgb.resize(static_cast<size_t>(r.w) * r.h * 3);
  r.depth.resize(static_cast<size_t>(r.w) * r.h);
}

Renderer::~Renderer() {
  mjr_freeContext(&impl_->con);
  mjv_freeScene(&impl_->scn);
}

int Renderer::width() const { return impl_->w; }
int Renderer::height() const { return impl_->h; }

void Renderer::render(const mjData_* data, int camera_id, cv::Mat* color_bgr, cv::Mat* depth_m) {
  Impl& r = *impl_;
  r.cam.type = mjCAMERA_FIXED;
  r.cam.fixedcamid = camera_id;
  r.scn.flags[mjRND_SEGMENT] = 0;
  r.scn.flags[mjRND_IDCOLOR] = 0;
  r.scn.flags[mjRND_SHADOW] = 1;
  r.scn.flags[mjRND_SKYBOX] = 1;
  mjv_updateScene(r.m, const_cast<mjData*>(data), &r.opt, nullptr, &r.cam, mjCAT_ALL, &r.scn);
  const mjrRect viewport = {0, 0, r.w, r.h};
  mjr_setBuffer(mjFB_OFFSCREEN, &r.con);
  mjr_render(viewport, &r.scn, &r.con);
  mjr_readPixels(color_bgr ? r.rgb.data() : nullptr, depth_m ? r.depth.data() : nullptr, viewport,
                 &r.con);
  if (color_bgr) {
    // GL rows run bottom-up and RGB; flip and reorder into OpenCV's BGR, top row first.
    cv::Mat rgb(r.h, r.w, CV_8UC3, r.rgb.data());
    cv::Mat out(r.h, r.w, CV_8UC3);
    for (int y = 0; y < r.h; ++y) {
      const unsigned char* src = rgb.ptr<unsigned char>(r.h - 1 - y);
      unsigned char* dst = out.ptr<unsigned char>(y);
      for (int x = 0; x < r.w; ++x) {
        dst[3 * x + 0] = src[3 * x + 2];
        dst[3 * x + 1] = src[3 * x + 1];
        dst[3 * x + 2] = src[3 * x + 0];
      }
    }
    *color_bgr = out;
  }
  if (depth_m) {
    // Depth buffer d in [0, 1] to metric z: z = near / (1 - d (1 - near/far)).
    const double extent = r.m->stat.extent;
    const double znear = r.m->vis.map.znear * extent;
    const double zfar = r.m->vis.map.zfar * extent;
    cv::Mat out(r.h, r.w, CV_32FC1);
    for (int y = 0; y < r.h; ++y) {
      const float* src = r.depth.data() + static_cast<size_t>(r.h - 1 - y) * r.w;
      float* dst = out.ptr<float>(y);
      for (int x = 0; x < r.w; ++x) {
        const double d = src[x];
        dst[x] = d >= 1.0 ? 0.0f : static_cast<float>(znear / (1.0 - d * (1.0 - znear / zfar)));
      }
    }
    *depth_m = out;
  }
}

cv::Mat Renderer::renderGeomIds(const mjData_* data, int camera_id) {
  Impl& r = *impl_;
  r.cam.type = mjCAMERA_FIXED;
  r.cam.fixedcamid = camera_id;
  mjv_updateScene(r.m, const_cast<mjData*>(data), &r.opt, nullptr, &r.cam, mjCAT_ALL, &r.scn);
  r.scn.flags[mjRND_SEGMENT] = 1;
  r.scn.flags[mjRND_IDCOLOR] = 1;
  r.scn.flags[mjRND_SHADOW] = 0;
  r.scn.flags[mjRND_SKYBOX] = 0;
  const mjrRect viewport = {0, 0, r.w, r.h};
  mjr_setBuffer(mjFB_OFFSCREEN, &r.con);
  mjr_render(viewport, &r.scn, &r.con);
  mjr_readPixels(r.rgb.data(), nullptr, viewport, &r.con);
  r.scn.flags[mjRND_SEGMENT] = 0;
  r.scn.flags[mjRND_IDCOLOR] = 0;
  cv::Mat ids(r.h, r.w, CV_32SC1);
  for (int y = 0; y < r.h; ++y) {
    const unsigned char* src = r.rgb.data() + static_cast<size_t>(r.h - 1 - y) * r.w * 3;
    int* dst = ids.ptr<int>(y);
    for (int x = 0; x < r.w; ++x) {
      // IDCOLOR encodes segid + 1 in RGB (red = low byte); 0 = nothing drawn.
      const int seg = src[3 * x] + (src[3 * x + 1] << 8) + (src[3 * x + 2] << 16) - 1;
      int geom = -1;
      if (seg >= 0 && seg < r.scn.ngeom && r.scn.geoms[seg].objtype == mjOBJ_GEOM)
        geom = r.scn.geoms[seg].objid;
      dst[x] = geom;
    }
  }
  return ids;
}

}  // namespace nudge::sim

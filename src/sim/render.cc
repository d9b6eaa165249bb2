// Offscreen rendering through EGL on Mesa and ffmpeg output (design.md section 5).
#include "cml/sim/render.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <mujoco/mujoco.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "cml/error.h"
#include "mujoco_errors.h"

namespace cml::sim {
namespace {

// Visual geoms a scene can hold (the repository's plants have tens).
constexpr int kMaxSceneGeoms = 1000;

std::string ShellQuote(const std::string& text) {
  std::string quoted = "'";
  for (char c : text) {
    if (c == '\'') {
      quoted += "'\\''";
    } else {
      quoted += c;
    }
  }
  return quoted + "'";
}

// A temporary name beside path; throws when the folder does not exist.
std::string TemporaryBeside(const std::string& path) {
  const std::filesystem::path target(path);
  const std::filesystem::path folder =
      target.parent_path().empty() ? std::filesystem::path(".") : target.parent_path();
  std::error_code error;
  if (!std::filesystem::is_directory(folder, error)) {
    throw Error(Where(path) + ": output folder '" + folder.string() +
                "' does not exist; create it first");
  }
  return (folder / ("." + target.filename().string() + ".tmp-" + std::to_string(::getpid())))
      .string();
}

// Rotates a direction about y by angle.
void RotateY(float* v, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  const double x = c * v[0] + s * v[2];
  const double z = -s * v[0] + c * v[2];
  v[0] = static_cast<float>(x);
  v[2] = static_cast<float>(z);
}

// Rotates a point about the y axis through pivot (x and z of the pivot) by angle.
void RotateYAbout(float* v, const double* pivot, double angle) {
  float relative[3] = {static_cast<float>(v[0] - pivot[0]), v[1],
                       static_cast<float>(v[2] - pivot[2])};
  RotateY(relative, angle);
  v[0] = static_cast<float>(relative[0] + pivot[0]);
  v[2] = static_cast<float>(relative[2] + pivot[2]);
}

// Runs ffmpeg on one raw RGB stream and waits for it; throws on failure.
std::FILE* OpenFfmpeg(int width, int height, double fps, const std::string& format,
                      const std::string& extra, const std::string& output) {
  const std::string command = "ffmpeg -loglevel error -y -f rawvideo -pix_fmt rgb24 -s " +
                              std::to_string(width) + "x" + std::to_string(height) + " -r " +
                              std::to_string(fps) + " -i - " + extra + " -f " + format + " " +
                              ShellQuote(output);
  std::FILE* pipe = ::popen(command.c_str(), "w");
  if (!pipe) throw Error("cannot start ffmpeg (is it installed?): " + command);
  return pipe;
}

}  // namespace

bool VideoAvailable() { return true; }

struct Renderer::Impl {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  mjvScene scene;
  mjvCamera camera;
  mjvOption option;
  mjrContext gl;
  bool scene_made = false, gl_made = false;
  RenderOptions options;
  std::vector<unsigned char> flipped, rgb;

  ~Impl() {
    if (gl_made) mjr_freeContext(&gl);
    if (scene_made) mjv_freeScene(&scene);
    if (context != EGL_NO_CONTEXT) {
      eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      eglDestroyContext(display, context);
    }
    if (display != EGL_NO_DISPLAY) eglTerminate(display);
  }

  // The EGL context, the scene and the offscreen buffer for model m.
  void Init(const mjModel* m, const RenderOptions& render_options) {
    Impl& r = *this;
    r.options = render_options;
    if (r.options.width < 16 || r.options.height < 16 || r.options.width > m->vis.global.offwidth ||
        r.options.height > m->vis.global.offheight) {
      throw Error("RenderOptions: width x height must be 16x16 to the model's offscreen size " +
                  std::to_string(m->vis.global.offwidth) + "x" +
                  std::to_string(m->vis.global.offheight));
    }
    // A surfaceless Mesa display and an OpenGL context without a window.
    auto get_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
        eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (!get_display) throw Error("EGL: eglGetPlatformDisplayEXT is not available");
    r.display = get_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    EGLint major = 0, minor = 0;
    if (r.display == EGL_NO_DISPLAY || !eglInitialize(r.display, &major, &minor)) {
      r.display = EGL_NO_DISPLAY;
      throw Error("EGL: cannot initialize the surfaceless Mesa display (libegl-mesa0 installed?)");
    }
    const EGLint attributes[] = {EGL_SURFACE_TYPE,
                                 EGL_PBUFFER_BIT,
                                 EGL_RED_SIZE,
                                 8,
                                 EGL_GREEN_SIZE,
                                 8,
                                 EGL_BLUE_SIZE,
                                 8,
                                 EGL_ALPHA_SIZE,
                                 8,
                                 EGL_DEPTH_SIZE,
                                 24,
                                 EGL_STENCIL_SIZE,
                                 8,
                                 EGL_RENDERABLE_TYPE,
                                 EGL_OPENGL_BIT,
                                 EGL_NONE};
    EGLConfig config = nullptr;
    EGLint configs = 0;
    if (!eglChooseConfig(r.display, attributes, &config, 1, &configs) || configs < 1) {
      throw Error("EGL: no RGBA8 config with depth and pbuffer support");
    }
    if (!eglBindAPI(EGL_OPENGL_API)) throw Error("EGL: cannot bind the OpenGL API");
    r.context = eglCreateContext(r.display, config, EGL_NO_CONTEXT, nullptr);
    if (r.context == EGL_NO_CONTEXT) throw Error("EGL: cannot create an OpenGL context");
    if (!eglMakeCurrent(r.display, EGL_NO_SURFACE, EGL_NO_SURFACE, r.context)) {
      throw Error("EGL: cannot make the context current");
    }
    // MuJoCo scene and offscreen buffer.
    mjv_defaultScene(&r.scene);
    CallMujoco("renderer", "mjv_makeScene", [&] { mjv_makeScene(m, &r.scene, kMaxSceneGeoms); });
    r.scene_made = true;
    mjv_defaultCamera(&r.camera);
    mjv_defaultOption(&r.option);
    mjr_defaultContext(&r.gl);
    CallMujoco("renderer", "mjr_makeContext", [&] { mjr_makeContext(m, &r.gl, mjFONTSCALE_100); });
    r.gl_made = true;
    mjr_setBuffer(mjFB_OFFSCREEN, &r.gl);
    if (r.gl.currentBuffer != mjFB_OFFSCREEN) throw Error("MuJoCo: offscreen buffer unavailable");
    const std::size_t bytes = static_cast<std::size_t>(r.options.width) * r.options.height * 3;
    r.flipped.resize(bytes);
    r.rgb.resize(bytes);
  }

  // The scene of (m, d) seen looking at lookat, the world turned by tilt about y there.
  const std::vector<unsigned char>& Draw(const mjModel* m, mjData* d, const double lookat[3],
                                         double tilt) {
    Impl& r = *this;
    // Look at the given point from the configured angle.
    r.camera.type = mjCAMERA_FREE;
    r.camera.distance = r.options.camera_distance_m;
    r.camera.azimuth = r.options.camera_azimuth_deg;
    r.camera.elevation = r.options.camera_elevation_deg;
    for (int k = 0; k < 3; ++k) r.camera.lookat[k] = lookat[k];
    CallMujoco("renderer", "mjv_updateScene",
               [&] { mjv_updateScene(m, d, &r.option, nullptr, &r.camera, mjCAT_ALL, &r.scene); });
    // Tilt the world (not the camera) about the point looked at, so that gravity points down on
    // screen: the floor becomes a visible ramp.
    const double* pivot = r.camera.lookat;
    for (int g = 0; g < r.scene.ngeom; ++g) {
      mjvGeom& geom = r.scene.geoms[g];
      RotateYAbout(geom.pos, pivot, tilt);
      float columns[3][3];
      for (int row = 0; row < 3; ++row) {
        for (int col = 0; col < 3; ++col) columns[col][row] = geom.mat[3 * row + col];
      }
      for (auto& column : columns) RotateY(column, tilt);
      for (int row = 0; row < 3; ++row) {
        for (int col = 0; col < 3; ++col) geom.mat[3 * row + col] = columns[col][row];
      }
    }
    for (int l = 0; l < r.scene.nlight; ++l) {
      RotateYAbout(r.scene.lights[l].pos, pivot, tilt);
      RotateY(r.scene.lights[l].dir, tilt);
    }
    // Draw, read back (rows come bottom-up) and flip.
    const mjrRect viewport = {0, 0, r.options.width, r.options.height};
    CallMujoco("renderer", "mjr_render", [&] { mjr_render(viewport, &r.scene, &r.gl); });
    CallMujoco("renderer", "mjr_readPixels",
               [&] { mjr_readPixels(r.flipped.data(), nullptr, viewport, &r.gl); });
    const std::size_t row_bytes = static_cast<std::size_t>(r.options.width) * 3;
    for (int row = 0; row < r.options.height; ++row) {
      std::memcpy(r.rgb.data() + row * row_bytes,
                  r.flipped.data() + (r.options.height - 1 - row) * row_bytes, row_bytes);
    }
    return r.rgb;
  }
};

Renderer::Renderer(const PlantRun& run, RenderOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->Init(run.model(), options);
}

Renderer::~Renderer() = default;

const std::vector<unsigned char>& Renderer::Render(const PlantRun& run) {
  // Follow the whole model's centre of mass; gravity turned about y (a slope knob: downhill
  // is -x) is turned back to point down.
  const mjModel* m = run.model();
  const double* g = m->opt.gravity;
  const double slope = g[0] == 0.0 && g[2] == 0.0 ? 0.0 : std::atan2(-g[0], -g[2]);
  return impl_->Draw(m, run.data(), run.data()->subtree_com, -slope);
}

int Renderer::width() const { return impl_->options.width; }
int Renderer::height() const { return impl_->options.height; }

VideoWriter::VideoWriter(std::string path, int width, int height, double fps)
    : path_(std::move(path)),
      temp_path_(TemporaryBeside(path_)),
      frame_bytes_(static_cast<std::size_t>(width) * height * 3) {
  pipe_ =
      OpenFfmpeg(width, height, fps, "mp4", "-pix_fmt yuv420p -movflags +faststart", temp_path_);
}

VideoWriter::~VideoWriter() {
  if (pipe_) {
    ::pclose(pipe_);
    std::remove(temp_path_.c_str());
  }
}

void VideoWriter::AddFrame(const std::vector<unsigned char>& rgb) {
  if (rgb.size() != frame_bytes_) {
    throw Error("VideoWriter: expected a frame of " + std::to_string(frame_bytes_) +
                " bytes, got " + std::to_string(rgb.size()));
  }
  if (std::fwrite(rgb.data(), 1, rgb.size(), pipe_) != rgb.size()) {
    throw Error(Where(path_) + ": ffmpeg stopped accepting frames");
  }
}

void VideoWriter::Close() {
  const int status = ::pclose(pipe_);
  pipe_ = nullptr;
  if (status != 0) {
    std::remove(temp_path_.c_str());
    throw Error(Where(path_) + ": ffmpeg failed to write the video");
  }
  std::error_code error;
  std::filesystem::rename(temp_path_, path_, error);
  if (error) {
    std::remove(temp_path_.c_str());
    throw Error(Where(path_) + ": cannot rename the finished video: " + error.message());
  }
}

void WritePng(const std::string& path, const std::vector<unsigned char>& rgb, int width,
              int height) {
  if (rgb.size() != static_cast<std::size_t>(width) * height * 3) {
    throw Error("WritePng: expected width x height x 3 bytes");
  }
  const std::string temp = TemporaryBeside(path);
  std::FILE* pipe = OpenFfmpeg(width, height, 1.0, "image2", "-frames:v 1 -c:v png", temp);
  const bool written = std::fwrite(rgb.data(), 1, rgb.size(), pipe) == rgb.size();
  const int status = ::pclose(pipe);
  std::error_code error;
  if (written && status == 0) std::filesystem::rename(temp, path, error);
  if (!written || status != 0 || error) {
    std::remove(temp.c_str());
    throw Error(Where(path) + ": ffmpeg failed to write the png");
  }
}

}  // namespace cml::sim

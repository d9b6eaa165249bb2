// Seeing a plant: offscreen rendering through EGL on Mesa (headless, no X server) and
// frames piped to ffmpeg for an mp4 video or a png still. Built only where EGL is found
// (CMake option CML_SIM_VIDEO); elsewhere VideoAvailable() is false and the constructors
// throw cml::Error saying so.
#pragma once

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "cml/sim/plant.h"

namespace cml::sim {

// True when this build can render.
bool VideoAvailable();

struct RenderOptions {
  int width = 640;
  int height = 480;
  double camera_distance_m = 2.2;
  double camera_azimuth_deg = 120.0;  // seen from the front left
  double camera_elevation_deg = -15.0;
};

// An EGL context and a MuJoCo scene for a plant's run. The camera follows the whole model's
// centre of mass and the scene is tilted so that the run's gravity points down on screen (a
// slope knob: a ramp looks like a ramp). Not thread-safe.
class Renderer {
 public:
  // Throws cml::Error when EGL or the OpenGL context cannot be created.
  explicit Renderer(const PlantRun& run, RenderOptions options = {});
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Renders the run's current state; returns RGB bytes, width x height x 3, top row first.
  const std::vector<unsigned char>& Render(const PlantRun& run);
  int width() const;
  int height() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// RGB frames into an H.264 mp4 through ffmpeg (popen). Written to a temporary file beside
// path and renamed by Close(), so no partial video is left; destroyed without Close(), it
// removes the temporary file.
class VideoWriter {
 public:
  // Throws cml::Error when ffmpeg cannot be started or path's folder does not exist.
  VideoWriter(std::string path, int width, int height, double fps);
  ~VideoWriter();
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  void AddFrame(const std::vector<unsigned char>& rgb);
  // Finishes the video; throws cml::Error when ffmpeg failed.
  void Close();

 private:
  std::string path_;
  std::string temp_path_;
  std::size_t frame_bytes_ = 0;
  std::FILE* pipe_ = nullptr;
};

// One RGB frame as a png through ffmpeg, written atomically. Throws cml::Error.
void WritePng(const std::string& path, const std::vector<unsigned char>& rgb, int width,
              int height);

}  // namespace cml::sim

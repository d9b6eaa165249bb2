// Builds without EGL: rendering reports that it is unavailable.
#include "cml/error.h"
#include "cml/sim/render.h"

namespace cml::sim {
namespace {

[[noreturn]] void Unavailable() {
  throw Error(
      "video and snapshots need EGL; this cml was built without it (install "
      "libegl-dev and reconfigure with -DCML_SIM_VIDEO=ON)");
}

}  // namespace

bool VideoAvailable() { return false; }

struct Renderer::Impl {};
Renderer::Renderer(const PlantRun&, RenderOptions) { Unavailable(); }
Renderer::~Renderer() = default;
const std::vector<unsigned char>& Renderer::Render(const PlantRun&) { Unavailable(); }
int Renderer::width() const { return 0; }
int Renderer::height() const { return 0; }

VideoWriter::VideoWriter(std::string, int, int, double) { Unavailable(); }
VideoWriter::~VideoWriter() = default;
void VideoWriter::AddFrame(const std::vector<unsigned char>&) { Unavailable(); }
void VideoWriter::Close() { Unavailable(); }

void WritePng(const std::string&, const std::vector<unsigned char>&, int, int) { Unavailable(); }

}  // namespace cml::sim

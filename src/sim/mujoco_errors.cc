#include "mujoco_errors.h"

#include <mujoco/mujoco.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <mutex>

namespace cml::sim {
namespace {

thread_local std::jmp_buf* error_jump = nullptr;
thread_local std::array<char, 1024> error_text{};

[[noreturn]] void OnMujocoError(const char* message) {
  std::snprintf(error_text.data(), error_text.size(), "%s", message);
  if (error_jump) std::longjmp(*error_jump, 1);
  // Outside a guarded call: MuJoCo's contract is that the handler never returns.
  std::fprintf(stderr, "cml: MuJoCo fatal error: %s\n", message);
  std::_Exit(3);
}

}  // namespace

namespace detail {
std::jmp_buf*& MujocoErrorJump() { return error_jump; }
const char* MujocoErrorText() { return error_text.data(); }
}  // namespace detail

void InstallMujocoHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_warning = [](const char*) {};
    mju_user_error = OnMujocoError;
  });
}

}  // namespace cml::sim

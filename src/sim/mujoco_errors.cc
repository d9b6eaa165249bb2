#include "mujoco_errors.h"

#include <mujoco/mujoco.h>

#include <array>
#include <csetjmp>
#include <cstdio>
#include <cstdlib>
#include <mutex>

namespace cml::sim {
namespace {

// The innermost guarded call of this thread; frames chain to the outer ones.
struct GuardFrame {
  std::jmp_buf jump;
  GuardFrame* outer;
};
thread_local GuardFrame* innermost = nullptr;
thread_local std::array<char, 1024> error_text{};

[[noreturn]] void OnMujocoError(const char* message) {
  std::snprintf(error_text.data(), error_text.size(), "%s", message);
  if (innermost) std::longjmp(innermost->jump, 1);
  // Outside a guarded call: MuJoCo's contract is that the handler never returns.
  std::fprintf(stderr, "cml: MuJoCo fatal error: %s\n", message);
  std::_Exit(3);
}

}  // namespace

namespace detail {

bool RunGuarded(void (*fn)(const void*), const void* arg) {
  GuardFrame frame;
  frame.outer = innermost;
  innermost = &frame;
  if (setjmp(frame.jump) != 0) {
    innermost = frame.outer;
    return false;
  }
  fn(arg);
  innermost = frame.outer;
  return true;
}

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

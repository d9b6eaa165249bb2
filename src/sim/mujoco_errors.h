// MuJoCo's fatal errors (mju_error: out of memory, its arena full) as values. They must not
// return into MuJoCo, and MuJoCo's default handler waits for Enter and exits the process.
// cml's handler jumps back to the guarded call that raised them instead, which turns them
// into a status or a cml::Error. The frames it jumps over are MuJoCo's C frames and one
// lambda's, so nothing with a destructor is skipped: a guarded lambda makes one MuJoCo call.
#pragma once

#include <string>

#include "cml/error.h"

namespace cml::sim {

// Once per process: warnings are silent (cml reads them from mjData::warning), fatal errors
// go to the innermost GuardMujoco of the calling thread.
void InstallMujocoHandlers();

namespace detail {
// Runs fn(arg) with a jump target for the handler; false when MuJoCo raised a fatal error.
// Kept out of line and free of objects, so nothing lives across its setjmp.
bool RunGuarded(void (*fn)(const void*), const void* arg);
const char* MujocoErrorText();  // the last fatal error of the calling thread
}  // namespace detail

// Runs call(), a lambda around one MuJoCo call; returns MuJoCo's fatal error, or "".
template <typename Call>
std::string GuardMujoco(const Call& call) {
  const auto run = [](const void* c) { (*static_cast<const Call*>(c))(); };
  return detail::RunGuarded(run, &call) ? std::string() : std::string(detail::MujocoErrorText());
}

// Runs call() as GuardMujoco does; a fatal error becomes
// cml::Error("<where>: MuJoCo error in <what>: <message>").
template <typename Call>
void CallMujoco(const std::string& where, const char* what, const Call& call) {
  const std::string error = GuardMujoco(call);
  if (!error.empty()) throw Error(where + ": MuJoCo error in " + what + ": " + error);
}

}  // namespace cml::sim

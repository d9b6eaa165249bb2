// MuJoCo's fatal errors come back as values instead of ending the process.
#include "mujoco_errors.h"

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <string>

#include "cml/error.h"

namespace cml::sim {
namespace {

TEST(MujocoErrorsTest, AFatalErrorReturnsToTheGuardedCall) {
  InstallMujocoHandlers();
  EXPECT_EQ(GuardMujoco([] {}), "");
  EXPECT_EQ(GuardMujoco([] { mju_error("arena full"); }), "arena full");
  // Nested guards: the inner one catches, the outer one sees a normal return.
  std::string inner;
  EXPECT_EQ(GuardMujoco([&] { inner = GuardMujoco([] { mju_error("inner"); }); }), "");
  EXPECT_EQ(inner, "inner");
  try {
    CallMujoco("model.xml", "mj_step", [] { mju_error("Stack overflow"); });
    FAIL() << "expected cml::Error";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "model.xml: MuJoCo error in mj_step: Stack overflow");
  }
}

}  // namespace
}  // namespace cml::sim

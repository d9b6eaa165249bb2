// Messages that quote input stay printable text, whatever bytes the input holds: random
// bytes fed to every reader (CSV logs and their columns, model files, objective specs,
// criterion and mode names) give either a result or an error whose message is valid
// UTF-8 without control characters, and no longer than a bound.
#include <gtest/gtest.h>

#include <random>
#include <string>
#include <vector>

#include "cml/criterion.h"
#include "cml/error.h"
#include "cml/io/csv_log.h"
#include "cml/io/model_json.h"
#include "cml/io/transitions.h"
#include "cml/objective.h"
#include "io_test_util.h"
#include "test_util.h"

namespace cml {
namespace {

using cml::testing::ErrorOf;
using cml::testing::ScratchDir;
using cml::testing::WriteFile;

// A message quotes a few cut excerpts of its input beside a path and a fixed text.
constexpr std::size_t kMaxMessageBytes = 2000;

// True when text is valid UTF-8 with no C0 or C1 control character, decoded here code
// point by code point (independently of cml::Printable).
::testing::AssertionResult IsPrintableText(const std::string& text) {
  if (text.size() > kMaxMessageBytes) {
    return ::testing::AssertionFailure() << text.size() << " bytes";
  }
  for (std::size_t i = 0; i < text.size();) {
    const auto lead = static_cast<unsigned char>(text[i]);
    const int length = lead < 0x80       ? 1
                       : lead >> 5 == 6  ? 2
                       : lead >> 4 == 14 ? 3
                       : lead >> 3 == 30 ? 4
                                         : 0;
    if (length == 0 || i + length > text.size()) {
      return ::testing::AssertionFailure() << "byte " << int{lead} << " at " << i;
    }
    unsigned code = length == 1 ? lead : lead & (0x7f >> length);
    for (int k = 1; k < length; ++k) {
      const auto next = static_cast<unsigned char>(text[i + k]);
      if (next >> 6 != 2) return ::testing::AssertionFailure() << "continuation at " << i + k;
      code = code << 6 | (next & 0x3f);
    }
    constexpr unsigned kShortest[] = {0, 0, 0x80, 0x800, 0x10000};
    const bool valid =
        code >= kShortest[length] && code <= 0x10ffff && !(code >= 0xd800 && code <= 0xdfff);
    const bool control = code < 0x20 || (code >= 0x7f && code <= 0x9f);
    if (!valid || control)
      return ::testing::AssertionFailure() << "code point " << code << " at " << i;
    i += length;
  }
  return ::testing::AssertionSuccess();
}

// Random bytes, biased towards the characters the readers look for.
std::string RandomBytes(std::mt19937& rng, std::size_t size) {
  static constexpr char kSyntax[] = ",\n\"{}[]:=. 0123456789e-+abc";
  std::uniform_int_distribution<int> byte(0, 255), pick(0, sizeof(kSyntax) - 2), coin(0, 1);
  std::string out(size, '\0');
  for (char& c : out) c = static_cast<char>(coin(rng) ? byte(rng) : kSyntax[pick(rng)]);
  return out;
}

TEST(MessagesTest, RandomBytesGivePrintableMessagesFromEveryReader) {
  std::mt19937 rng(71);
  std::uniform_int_distribution<std::size_t> size(1, 400);
  ScratchDir dir;
  // A file name that is itself not printable.
  const std::string file = dir.File("log\n\x1b[1m.csv");
  int errors = 0;
  for (int trial = 0; trial < 300; ++trial) {
    SCOPED_TRACE(::testing::Message() << "trial " << trial);
    const std::string bytes = RandomBytes(rng, size(rng));
    std::vector<std::string> messages;
    // A log: its header and rows, and columns asked for by random names.
    WriteFile(file, bytes);
    messages.push_back(ErrorOf([&] {
      io::CsvReader reader(file);
      reader.Select({0});
      std::vector<double> row(1);
      while (reader.ReadRow(row.data())) {
      }
    }));
    WriteFile(file, "t,x,u\n0,1,2\n0.1,2,3\n");
    const io::TransitionSpec spec{{"x", bytes.substr(0, 30)}, {"u"}, {}};
    messages.push_back(
        ErrorOf([&] { io::ReadTransitions(file, spec, [](const auto&, const auto&) {}); }));
    // A model file: random bytes, and a JSON string field holding escaped control bytes.
    messages.push_back(ErrorOf([&] { io::ModelFromJson(bytes, "model.json"); }));
    messages.push_back(ErrorOf([&] {
      io::ModelFromJson("{\"format\": \"\\u001b[31m\\u0007" + std::to_string(trial) + "\"}",
                        "model.json");
    }));
    // Specs and names typed on a command line or read from a file.
    messages.push_back(ErrorOf([&] { ParseObjectiveSpec(bytes); }));
    messages.push_back(
        ErrorOf([&] { Objective(ParseObjectiveSpec(bytes.substr(0, 20) + "=1"), {"x"}); }));
    messages.push_back(ErrorOf([&] { ParseCriterion(bytes); }));
    messages.push_back(ErrorOf([&] { ParseTargetMode(bytes); }));
    for (const std::string& m : messages) {
      EXPECT_TRUE(IsPrintableText(m));
      errors += !m.empty();
    }
  }
  // Nearly every random input is refused: the messages were really looked at.
  EXPECT_GT(errors, 300 * 6);
}

}  // namespace
}  // namespace cml

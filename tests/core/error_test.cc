// Tests of the message helpers: input text shown as printable text whatever its bytes.
#include "cml/error.h"

#include <gtest/gtest.h>

#include <string>

namespace cml {
namespace {

TEST(PrintableTest, KeepsTextAndUtf8AndEscapesTheRest) {
  EXPECT_EQ(Printable("pitch_rate"), "pitch_rate");
  EXPECT_EQ(Printable("θ₁ rad"), "θ₁ rad");  // two- and three-byte characters
  EXPECT_EQ(Printable("a\nb\tc\x7f"), "a\\x0ab\\x09c\\x7f");
  EXPECT_EQ(Printable("\x1b[31mred"), "\\x1b[31mred");      // no terminal escapes
  EXPECT_EQ(Printable("\xff\xfe"), "\\xff\\xfe");           // not UTF-8
  EXPECT_EQ(Printable("\xc3"), "\\xc3");                    // a sequence cut short
  EXPECT_EQ(Printable("\xc0\x80"), "\\xc0\\x80");           // overlong NUL
  EXPECT_EQ(Printable("\xed\xa0\x80"), "\\xed\\xa0\\x80");  // a surrogate
  EXPECT_EQ(Printable("\xc2\x85"), "\\xc2\\x85");           // C1 control (NEL)
  EXPECT_EQ(Printable(std::string("a\0b", 3)), "a\\x00b");
}

TEST(PrintableTest, LongTextIsCutWithAMark) {
  const std::string longer(100, 'x');
  EXPECT_EQ(Printable(longer), std::string(kQuotedChars, 'x') + "...");
  EXPECT_EQ(Printable(longer, 0), longer);
  EXPECT_EQ(Printable(std::string(kQuotedChars, 'x')), std::string(kQuotedChars, 'x'));
  // Characters, not bytes, are counted.
  std::string wide;
  for (std::size_t i = 0; i < kQuotedChars; ++i) wide += "é";
  EXPECT_EQ(Printable(wide), wide);
}

TEST(ByteSizeTest, PowersOfAThousandToOneDecimal) {
  EXPECT_EQ(ByteSize(0), "0 bytes");
  EXPECT_EQ(ByteSize(999), "999 bytes");
  EXPECT_EQ(ByteSize(1500), "1.5 kB");
  EXPECT_EQ(ByteSize(564569520), "564.6 MB");
  EXPECT_EQ(ByteSize(67'560'000'000), "67.6 GB");
  EXPECT_EQ(ByteSize(3'000'000'000'000'000'000u), "3000.0 PB");
}

TEST(PrintableTest, QuotedJoinedAndWhere) {
  EXPECT_EQ(Quoted("a\nb"), "'a\\x0ab'");
  EXPECT_EQ(JoinNames({}), "none");
  EXPECT_EQ(JoinNames({"x", "y\x01"}), "x, y\\x01");
  EXPECT_EQ(Where("log\n.csv", 3, 4), "log\\x0a.csv:3:4");
}

}  // namespace
}  // namespace cml

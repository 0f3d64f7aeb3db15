#include "nn/tokenizer.hpp"

#define PCRE2_CODE_UNIT_WIDTH 8
#include <pcre2.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <climits>
#include <iterator>
#include <mutex>
#include <string_view>
#include <unordered_map>

#include "engine/error.hpp"

namespace cow::nn {
namespace {

// The vocabulary's first 256 ids are bytes, the next 256 the same with "</w>"; the rest are
// merges, two specials last.
constexpr int32_t kMergeCount = 49152 - 256 - 2;
constexpr std::string_view kEndOfWord = "</w>";
constexpr size_t kMaxCachedWords = 1 << 16;

// ---------------------------------------------------------------------------------------------
// UTF-8

void appendUtf8(std::string& out, char32_t c) {
  if (c < 0x80) {
    out += static_cast<char>(c);
  } else if (c < 0x800) {
    out += static_cast<char>(0xC0 | (c >> 6));
    out += static_cast<char>(0x80 | (c & 0x3F));
  } else if (c < 0x10000) {
    out += static_cast<char>(0xE0 | (c >> 12));
    out += static_cast<char>(0x80 | ((c >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (c & 0x3F));
  } else {
    out += static_cast<char>(0xF0 | (c >> 18));
    out += static_cast<char>(0x80 | ((c >> 12) & 0x3F));
    out += static_cast<char>(0x80 | ((c >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (c & 0x3F));
  }
}

// Decodes one code point at s[i], advancing i; an invalid sequence yields U+FFFD for one byte,
// so that whatever comes in, PCRE2 (UTF mode) gets valid UTF-8.
char32_t nextUtf8(std::string_view s, size_t& i) {
  const auto byte = [&](size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char b0 = byte(i);
  int extra = 0;
  char32_t c = 0;
  char32_t min = 0;
  if (b0 < 0x80) {
    ++i;
    return b0;
  } else if ((b0 & 0xE0) == 0xC0) {
    extra = 1, c = b0 & 0x1F, min = 0x80;
  } else if ((b0 & 0xF0) == 0xE0) {
    extra = 2, c = b0 & 0x0F, min = 0x800;
  } else if ((b0 & 0xF8) == 0xF0) {
    extra = 3, c = b0 & 0x07, min = 0x10000;
  } else {
    ++i;
    return 0xFFFD;
  }
  if (i + extra >= s.size()) {
    ++i;
    return 0xFFFD;
  }
  for (int k = 1; k <= extra; ++k) {
    if ((byte(i + k) & 0xC0) != 0x80) {
      ++i;
      return 0xFFFD;
    }
    c = (c << 6) | (byte(i + k) & 0x3F);
  }
  if (c < min || c > 0x10FFFF || (c >= 0xD800 && c <= 0xDFFF)) {
    ++i;
    return 0xFFFD;
  }
  i += extra + 1;
  return c;
}

// Unicode White_Space, as Python's str.strip() and the regex module's \s see it.
bool isSpace(char32_t c) {
  return (c >= 0x09 && c <= 0x0D) || c == 0x20 || c == 0x85 || c == 0xA0 || c == 0x1680 ||
         (c >= 0x2000 && c <= 0x200A) || c == 0x2028 || c == 0x2029 || c == 0x202F || c == 0x205F ||
         c == 0x3000;
}

// Unicode's lower-case mapping (Python's str.lower(), Unicode 14) as runs: code points first..last,
// every `stride`-th one, map to c + delta. U+0130 (to two code points) is handled apart.
struct LowerRun {
  char32_t first, last;
  int32_t delta, stride;
};
constexpr LowerRun kLowerRuns[] = {
    {0x41, 0x5A, 32, 1},         {0xC0, 0xD6, 32, 1},         {0xD8, 0xDE, 32, 1},
    {0x100, 0x12E, 1, 2},        {0x132, 0x136, 1, 2},        {0x139, 0x147, 1, 2},
    {0x14A, 0x176, 1, 2},        {0x178, 0x178, -121, 1},     {0x179, 0x17D, 1, 2},
    {0x181, 0x181, 210, 1},      {0x182, 0x184, 1, 2},        {0x186, 0x186, 206, 1},
    {0x187, 0x187, 1, 1},        {0x189, 0x18A, 205, 1},      {0x18B, 0x18B, 1, 1},
    {0x18E, 0x18E, 79, 1},       {0x18F, 0x18F, 202, 1},      {0x190, 0x190, 203, 1},
    {0x191, 0x191, 1, 1},        {0x193, 0x193, 205, 1},      {0x194, 0x194, 207, 1},
    {0x196, 0x196, 211, 1},      {0x197, 0x197, 209, 1},      {0x198, 0x198, 1, 1},
    {0x19C, 0x19C, 211, 1},      {0x19D, 0x19D, 213, 1},      {0x19F, 0x19F, 214, 1},
    {0x1A0, 0x1A4, 1, 2},        {0x1A6, 0x1A6, 218, 1},      {0x1A7, 0x1A7, 1, 1},
    {0x1A9, 0x1A9, 218, 1},      {0x1AC, 0x1AC, 1, 1},        {0x1AE, 0x1AE, 218, 1},
    {0x1AF, 0x1AF, 1, 1},        {0x1B1, 0x1B2, 217, 1},      {0x1B3, 0x1B5, 1, 2},
    {0x1B7, 0x1B7, 219, 1},      {0x1B8, 0x1B8, 1, 1},        {0x1BC, 0x1BC, 1, 1},
    {0x1C4, 0x1C4, 2, 1},        {0x1C5, 0x1C5, 1, 1},        {0x1C7, 0x1C7, 2, 1},
    {0x1C8, 0x1C8, 1, 1},        {0x1CA, 0x1CA, 2, 1},        {0x1CB, 0x1DB, 1, 2},
    {0x1DE, 0x1EE, 1, 2},        {0x1F1, 0x1F1, 2, 1},        {0x1F2, 0x1F4, 1, 2},
    {0x1F6, 0x1F6, -97, 1},      {0x1F7, 0x1F7, -56, 1},      {0x1F8, 0x21E, 1, 2},
    {0x220, 0x220, -130, 1},     {0x222, 0x232, 1, 2},        {0x23A, 0x23A, 10795, 1},
    {0x23B, 0x23B, 1, 1},        {0x23D, 0x23D, -163, 1},     {0x23E, 0x23E, 10792, 1},
    {0x241, 0x241, 1, 1},        {0x243, 0x243, -195, 1},     {0x244, 0x244, 69, 1},
    {0x245, 0x245, 71, 1},       {0x246, 0x24E, 1, 2},        {0x370, 0x372, 1, 2},
    {0x376, 0x376, 1, 1},        {0x37F, 0x37F, 116, 1},      {0x386, 0x386, 38, 1},
    {0x388, 0x38A, 37, 1},       {0x38C, 0x38C, 64, 1},       {0x38E, 0x38F, 63, 1},
    {0x391, 0x3A1, 32, 1},       {0x3A3, 0x3AB, 32, 1},       {0x3CF, 0x3CF, 8, 1},
    {0x3D8, 0x3EE, 1, 2},        {0x3F4, 0x3F4, -60, 1},      {0x3F7, 0x3F7, 1, 1},
    {0x3F9, 0x3F9, -7, 1},       {0x3FA, 0x3FA, 1, 1},        {0x3FD, 0x3FF, -130, 1},
    {0x400, 0x40F, 80, 1},       {0x410, 0x42F, 32, 1},       {0x460, 0x480, 1, 2},
    {0x48A, 0x4BE, 1, 2},        {0x4C0, 0x4C0, 15, 1},       {0x4C1, 0x4CD, 1, 2},
    {0x4D0, 0x52E, 1, 2},        {0x531, 0x556, 48, 1},       {0x10A0, 0x10C5, 7264, 1},
    {0x10C7, 0x10C7, 7264, 1},   {0x10CD, 0x10CD, 7264, 1},   {0x13A0, 0x13EF, 38864, 1},
    {0x13F0, 0x13F5, 8, 1},      {0x1C90, 0x1CBA, -3008, 1},  {0x1CBD, 0x1CBF, -3008, 1},
    {0x1E00, 0x1E94, 1, 2},      {0x1E9E, 0x1E9E, -7615, 1},  {0x1EA0, 0x1EFE, 1, 2},
    {0x1F08, 0x1F0F, -8, 1},     {0x1F18, 0x1F1D, -8, 1},     {0x1F28, 0x1F2F, -8, 1},
    {0x1F38, 0x1F3F, -8, 1},     {0x1F48, 0x1F4D, -8, 1},     {0x1F59, 0x1F5F, -8, 2},
    {0x1F68, 0x1F6F, -8, 1},     {0x1F88, 0x1F8F, -8, 1},     {0x1F98, 0x1F9F, -8, 1},
    {0x1FA8, 0x1FAF, -8, 1},     {0x1FB8, 0x1FB9, -8, 1},     {0x1FBA, 0x1FBB, -74, 1},
    {0x1FBC, 0x1FBC, -9, 1},     {0x1FC8, 0x1FCB, -86, 1},    {0x1FCC, 0x1FCC, -9, 1},
    {0x1FD8, 0x1FD9, -8, 1},     {0x1FDA, 0x1FDB, -100, 1},   {0x1FE8, 0x1FE9, -8, 1},
    {0x1FEA, 0x1FEB, -112, 1},   {0x1FEC, 0x1FEC, -7, 1},     {0x1FF8, 0x1FF9, -128, 1},
    {0x1FFA, 0x1FFB, -126, 1},   {0x1FFC, 0x1FFC, -9, 1},     {0x2126, 0x2126, -7517, 1},
    {0x212A, 0x212A, -8383, 1},  {0x212B, 0x212B, -8262, 1},  {0x2132, 0x2132, 28, 1},
    {0x2160, 0x216F, 16, 1},     {0x2183, 0x2183, 1, 1},      {0x24B6, 0x24CF, 26, 1},
    {0x2C00, 0x2C2F, 48, 1},     {0x2C60, 0x2C60, 1, 1},      {0x2C62, 0x2C62, -10743, 1},
    {0x2C63, 0x2C63, -3814, 1},  {0x2C64, 0x2C64, -10727, 1}, {0x2C67, 0x2C6B, 1, 2},
    {0x2C6D, 0x2C6D, -10780, 1}, {0x2C6E, 0x2C6E, -10749, 1}, {0x2C6F, 0x2C6F, -10783, 1},
    {0x2C70, 0x2C70, -10782, 1}, {0x2C72, 0x2C72, 1, 1},      {0x2C75, 0x2C75, 1, 1},
    {0x2C7E, 0x2C7F, -10815, 1}, {0x2C80, 0x2CE2, 1, 2},      {0x2CEB, 0x2CED, 1, 2},
    {0x2CF2, 0x2CF2, 1, 1},      {0xA640, 0xA66C, 1, 2},      {0xA680, 0xA69A, 1, 2},
    {0xA722, 0xA72E, 1, 2},      {0xA732, 0xA76E, 1, 2},      {0xA779, 0xA77B, 1, 2},
    {0xA77D, 0xA77D, -35332, 1}, {0xA77E, 0xA786, 1, 2},      {0xA78B, 0xA78B, 1, 1},
    {0xA78D, 0xA78D, -42280, 1}, {0xA790, 0xA792, 1, 2},      {0xA796, 0xA7A8, 1, 2},
    {0xA7AA, 0xA7AA, -42308, 1}, {0xA7AB, 0xA7AB, -42319, 1}, {0xA7AC, 0xA7AC, -42315, 1},
    {0xA7AD, 0xA7AD, -42305, 1}, {0xA7AE, 0xA7AE, -42308, 1}, {0xA7B0, 0xA7B0, -42258, 1},
    {0xA7B1, 0xA7B1, -42282, 1}, {0xA7B2, 0xA7B2, -42261, 1}, {0xA7B3, 0xA7B3, 928, 1},
    {0xA7B4, 0xA7C2, 1, 2},      {0xA7C4, 0xA7C4, -48, 1},    {0xA7C5, 0xA7C5, -42307, 1},
    {0xA7C6, 0xA7C6, -35384, 1}, {0xA7C7, 0xA7C9, 1, 2},      {0xA7D0, 0xA7D0, 1, 1},
    {0xA7D6, 0xA7D8, 1, 2},      {0xA7F5, 0xA7F5, 1, 1},      {0xFF21, 0xFF3A, 32, 1},
    {0x10400, 0x10427, 40, 1},   {0x104B0, 0x104D3, 40, 1},   {0x10570, 0x1057A, 39, 1},
    {0x1057C, 0x1058A, 39, 1},   {0x1058C, 0x10592, 39, 1},   {0x10594, 0x10595, 39, 1},
    {0x10C80, 0x10CB2, 64, 1},   {0x118A0, 0x118BF, 32, 1},   {0x16E40, 0x16E5F, 32, 1},
    {0x1E900, 0x1E921, 34, 1}};

char32_t lowerOf(char32_t c) {
  const LowerRun* run = std::upper_bound(std::begin(kLowerRuns), std::end(kLowerRuns), c,
                                         [](char32_t v, const LowerRun& r) { return v < r.first; });
  if (run == std::begin(kLowerRuns)) return c;
  --run;
  if (c > run->last || (c - run->first) % run->stride != 0) return c;
  return static_cast<char32_t>(static_cast<int32_t>(c) + run->delta);
}

// Cased letters without a case pair (ª, ı, ĸ, IPA, small capitals, mathematical letters, ...).
constexpr std::pair<char32_t, char32_t> kUnpairedCased[] = {
    {0xAA, 0xAA},       {0xB5, 0xB5},       {0xBA, 0xBA},       {0x131, 0x131},
    {0x138, 0x138},     {0x149, 0x149},     {0x17F, 0x17F},     {0x18D, 0x18D},
    {0x19B, 0x19B},     {0x1AA, 0x1AB},     {0x1BA, 0x1BA},     {0x1BE, 0x1BE},
    {0x1F0, 0x1F0},     {0x221, 0x221},     {0x234, 0x239},     {0x255, 0x255},
    {0x258, 0x258},     {0x25A, 0x25A},     {0x25D, 0x25F},     {0x262, 0x262},
    {0x264, 0x264},     {0x267, 0x267},     {0x26D, 0x26E},     {0x270, 0x270},
    {0x273, 0x274},     {0x276, 0x27C},     {0x27E, 0x27F},     {0x281, 0x281},
    {0x284, 0x286},     {0x28D, 0x291},     {0x293, 0x293},     {0x295, 0x29C},
    {0x29F, 0x2B8},     {0x2C0, 0x2C1},     {0x2E0, 0x2E4},     {0x345, 0x345},
    {0x37A, 0x37A},     {0x390, 0x390},     {0x3B0, 0x3B0},     {0x3C2, 0x3C2},
    {0x3D0, 0x3D6},     {0x3F0, 0x3F1},     {0x3F5, 0x3F5},     {0x3FC, 0x3FC},
    {0x560, 0x560},     {0x587, 0x588},     {0x1C80, 0x1C88},   {0x1D00, 0x1D78},
    {0x1D7A, 0x1D7C},   {0x1D7E, 0x1D8D},   {0x1D8F, 0x1DBF},   {0x1E96, 0x1E9D},
    {0x1E9F, 0x1E9F},   {0x1F50, 0x1F50},   {0x1F52, 0x1F52},   {0x1F54, 0x1F54},
    {0x1F56, 0x1F56},   {0x1FB2, 0x1FB2},   {0x1FB4, 0x1FB4},   {0x1FB6, 0x1FB7},
    {0x1FBE, 0x1FBE},   {0x1FC2, 0x1FC2},   {0x1FC4, 0x1FC4},   {0x1FC6, 0x1FC7},
    {0x1FD2, 0x1FD3},   {0x1FD6, 0x1FD7},   {0x1FE2, 0x1FE4},   {0x1FE6, 0x1FE7},
    {0x1FF2, 0x1FF2},   {0x1FF4, 0x1FF4},   {0x1FF6, 0x1FF7},   {0x2071, 0x2071},
    {0x207F, 0x207F},   {0x2090, 0x209C},   {0x2102, 0x2102},   {0x2107, 0x2107},
    {0x210A, 0x2113},   {0x2115, 0x2115},   {0x2119, 0x211D},   {0x2124, 0x2124},
    {0x2128, 0x2128},   {0x212C, 0x212D},   {0x212F, 0x2131},   {0x2133, 0x2134},
    {0x2139, 0x2139},   {0x213C, 0x213F},   {0x2145, 0x2149},   {0x2C71, 0x2C71},
    {0x2C74, 0x2C74},   {0x2C77, 0x2C7D},   {0x2CE4, 0x2CE4},   {0xA69C, 0xA69D},
    {0xA730, 0xA731},   {0xA770, 0xA778},   {0xA78E, 0xA78E},   {0xA795, 0xA795},
    {0xA7AF, 0xA7AF},   {0xA7D3, 0xA7D3},   {0xA7D5, 0xA7D5},   {0xA7F8, 0xA7FA},
    {0xAB30, 0xAB52},   {0xAB54, 0xAB5A},   {0xAB5C, 0xAB68},   {0xFB00, 0xFB06},
    {0xFB13, 0xFB17},   {0x10780, 0x10780}, {0x10783, 0x10785}, {0x10787, 0x107B0},
    {0x107B2, 0x107BA}, {0x1D400, 0x1D454}, {0x1D456, 0x1D49C}, {0x1D49E, 0x1D49F},
    {0x1D4A2, 0x1D4A2}, {0x1D4A5, 0x1D4A6}, {0x1D4A9, 0x1D4AC}, {0x1D4AE, 0x1D4B9},
    {0x1D4BB, 0x1D4BB}, {0x1D4BD, 0x1D4C3}, {0x1D4C5, 0x1D505}, {0x1D507, 0x1D50A},
    {0x1D50D, 0x1D514}, {0x1D516, 0x1D51C}, {0x1D51E, 0x1D539}, {0x1D53B, 0x1D53E},
    {0x1D540, 0x1D544}, {0x1D546, 0x1D546}, {0x1D54A, 0x1D550}, {0x1D552, 0x1D6A5},
    {0x1D6A8, 0x1D6C0}, {0x1D6C2, 0x1D6DA}, {0x1D6DC, 0x1D6FA}, {0x1D6FC, 0x1D714},
    {0x1D716, 0x1D734}, {0x1D736, 0x1D74E}, {0x1D750, 0x1D76E}, {0x1D770, 0x1D788},
    {0x1D78A, 0x1D7A8}, {0x1D7AA, 0x1D7C2}, {0x1D7C4, 0x1D7CB}, {0x1DF00, 0x1DF09},
    {0x1DF0B, 0x1DF1E}, {0x1F130, 0x1F149}, {0x1F150, 0x1F169}, {0x1F170, 0x1F189}};

// Letters with case: upper-case ones (they have a lower-case mapping), the lower-case targets
// of those mappings, and the cased letters without a pair.
bool isCased(char32_t c) {
  if (c == 0x130 || lowerOf(c) != c) return true;
  for (const auto& [first, last] : kUnpairedCased) {
    if (c >= first && c <= last) return true;
  }
  for (const LowerRun& r : kLowerRuns) {
    const auto from = static_cast<char32_t>(static_cast<int32_t>(c) - r.delta);
    if (from >= r.first && from <= r.last && (from - r.first) % r.stride == 0) return true;
  }
  return false;
}

// Apostrophes, dots, modifier symbols and combining marks do not break a word for casing.
bool isCaseIgnorable(char32_t c) {
  return c == '\'' || c == '.' || c == ':' || c == '^' || c == '`' || c == 0xA8 || c == 0xAD ||
         c == 0xAF || c == 0xB4 || c == 0xB7 || c == 0xB8 || c == 0x2019 ||
         (c >= 0x2B0 && c <= 0x36F) || c == 0x384 || c == 0x385 || c == 0x387;
}

// Capital sigma lower-cases to the final form at the end of a word: after a cased letter and
// not before one (case-ignorable characters skipped both ways).
bool isFinalSigma(const std::u32string& s, size_t i) {
  size_t k = i;
  while (k > 0 && isCaseIgnorable(s[k - 1])) --k;
  if (k == 0 || !isCased(s[k - 1])) return false;
  k = i + 1;
  while (k < s.size() && isCaseIgnorable(s[k])) ++k;
  return k == s.size() || !isCased(s[k]);
}

void appendLower(std::string& out, char32_t c) {
  if (c < 0x80) {
    out += static_cast<char>(c >= 'A' && c <= 'Z' ? c + 32 : c);
    return;
  }
  if (c == 0x130) {  // İ lower-cases to i + combining dot above
    out += 'i';
    appendUtf8(out, 0x307);
    return;
  }
  c = lowerOf(c);
  appendUtf8(out, c);
}

// ---------------------------------------------------------------------------------------------
// HTML unescaping (Python's html.unescape for numeric references and the common named ones).

struct Entity {
  std::string_view name;
  char32_t value;
  bool legacy;  // also recognised without the ';' (HTML's legacy entities)
};

constexpr Entity kEntities[] = {
    {"amp", '&', true},        {"lt", '<', true},        {"gt", '>', true},
    {"quot", '"', true},       {"apos", '\'', false},    {"nbsp", 0xA0, true},
    {"iexcl", 0xA1, true},     {"cent", 0xA2, true},     {"pound", 0xA3, true},
    {"curren", 0xA4, true},    {"yen", 0xA5, true},      {"brvbar", 0xA6, true},
    {"sect", 0xA7, true},      {"uml", 0xA8, true},      {"copy", 0xA9, true},
    {"ordf", 0xAA, true},      {"laquo", 0xAB, true},    {"not", 0xAC, true},
    {"shy", 0xAD, true},       {"reg", 0xAE, true},      {"macr", 0xAF, true},
    {"deg", 0xB0, true},       {"plusmn", 0xB1, true},   {"sup2", 0xB2, true},
    {"sup3", 0xB3, true},      {"acute", 0xB4, true},    {"micro", 0xB5, true},
    {"para", 0xB6, true},      {"middot", 0xB7, true},   {"cedil", 0xB8, true},
    {"sup1", 0xB9, true},      {"ordm", 0xBA, true},     {"raquo", 0xBB, true},
    {"frac14", 0xBC, true},    {"frac12", 0xBD, true},   {"frac34", 0xBE, true},
    {"iquest", 0xBF, true},    {"Agrave", 0xC0, true},   {"Aacute", 0xC1, true},
    {"Acirc", 0xC2, true},     {"Atilde", 0xC3, true},   {"Auml", 0xC4, true},
    {"Aring", 0xC5, true},     {"AElig", 0xC6, true},    {"Ccedil", 0xC7, true},
    {"Egrave", 0xC8, true},    {"Eacute", 0xC9, true},   {"Ecirc", 0xCA, true},
    {"Euml", 0xCB, true},      {"Igrave", 0xCC, true},   {"Iacute", 0xCD, true},
    {"Icirc", 0xCE, true},     {"Iuml", 0xCF, true},     {"ETH", 0xD0, true},
    {"Ntilde", 0xD1, true},    {"Ograve", 0xD2, true},   {"Oacute", 0xD3, true},
    {"Ocirc", 0xD4, true},     {"Otilde", 0xD5, true},   {"Ouml", 0xD6, true},
    {"times", 0xD7, true},     {"Oslash", 0xD8, true},   {"Ugrave", 0xD9, true},
    {"Uacute", 0xDA, true},    {"Ucirc", 0xDB, true},    {"Uuml", 0xDC, true},
    {"Yacute", 0xDD, true},    {"THORN", 0xDE, true},    {"szlig", 0xDF, true},
    {"agrave", 0xE0, true},    {"aacute", 0xE1, true},   {"acirc", 0xE2, true},
    {"atilde", 0xE3, true},    {"auml", 0xE4, true},     {"aring", 0xE5, true},
    {"aelig", 0xE6, true},     {"ccedil", 0xE7, true},   {"egrave", 0xE8, true},
    {"eacute", 0xE9, true},    {"ecirc", 0xEA, true},    {"euml", 0xEB, true},
    {"igrave", 0xEC, true},    {"iacute", 0xED, true},   {"icirc", 0xEE, true},
    {"iuml", 0xEF, true},      {"eth", 0xF0, true},      {"ntilde", 0xF1, true},
    {"ograve", 0xF2, true},    {"oacute", 0xF3, true},   {"ocirc", 0xF4, true},
    {"otilde", 0xF5, true},    {"ouml", 0xF6, true},     {"divide", 0xF7, true},
    {"oslash", 0xF8, true},    {"ugrave", 0xF9, true},   {"uacute", 0xFA, true},
    {"ucirc", 0xFB, true},     {"uuml", 0xFC, true},     {"yacute", 0xFD, true},
    {"thorn", 0xFE, true},     {"yuml", 0xFF, true},     {"OElig", 0x152, false},
    {"oelig", 0x153, false},   {"ndash", 0x2013, false}, {"mdash", 0x2014, false},
    {"lsquo", 0x2018, false},  {"rsquo", 0x2019, false}, {"sbquo", 0x201A, false},
    {"ldquo", 0x201C, false},  {"rdquo", 0x201D, false}, {"bdquo", 0x201E, false},
    {"dagger", 0x2020, false}, {"bull", 0x2022, false},  {"hellip", 0x2026, false},
    {"prime", 0x2032, false},  {"euro", 0x20AC, false},  {"trade", 0x2122, false},
    {"larr", 0x2190, false},   {"rarr", 0x2192, false},  {"hearts", 0x2665, false},
};

const Entity* findEntity(std::string_view name) {
  for (const Entity& e : kEntities) {
    if (e.name == name) return &e;
  }
  return nullptr;
}

// What HTML makes of the numeric reference &#n; : Windows-1252 for the C1 range, U+FFFD for
// NUL, surrogates and out-of-range values, nothing for the other non-characters.
void appendCharRef(std::string& out, uint32_t n) {
  static constexpr char16_t kCp1252[32] = {
      0x20AC, 0x81,   0x201A, 0x0192, 0x201E, 0x2026, 0x2020, 0x2021, 0x02C6, 0x2030, 0x0160,
      0x2039, 0x0152, 0x8D,   0x017D, 0x8F,   0x90,   0x2018, 0x2019, 0x201C, 0x201D, 0x2022,
      0x2013, 0x2014, 0x02DC, 0x2122, 0x0161, 0x203A, 0x0153, 0x9D,   0x017E, 0x0178};
  if (n == 0) return appendUtf8(out, 0xFFFD);
  if (n == 0x0D) return appendUtf8(out, 0x0D);
  if (n >= 0x80 && n <= 0x9F) return appendUtf8(out, kCp1252[n - 0x80]);
  if ((n >= 0xD800 && n <= 0xDFFF) || n > 0x10FFFF) return appendUtf8(out, 0xFFFD);
  const bool invalid = (n >= 0x01 && n <= 0x08) || n == 0x0B || (n >= 0x0E && n <= 0x1F) ||
                       (n >= 0x7F && n <= 0x9F) || (n >= 0xFDD0 && n <= 0xFDEF) ||
                       (n & 0xFFFE) == 0xFFFE;
  if (invalid) return;
  appendUtf8(out, n);
}

bool isHexDigit(char c) {
  return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F');
}
uint32_t hexValue(char c) {
  if (c <= '9') return c - '0';
  return (c | 0x20) - 'a' + 10;
}

std::string htmlUnescape(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  size_t i = 0;
  while (i < s.size()) {
    if (s[i] != '&') {
      out += s[i++];
      continue;
    }
    size_t j = i + 1;
    if (j < s.size() && s[j] == '#') {
      ++j;
      const bool hex = j < s.size() && (s[j] == 'x' || s[j] == 'X');
      if (hex) ++j;
      const size_t digits = j;
      uint32_t n = 0;
      while (j < s.size() && (hex ? isHexDigit(s[j]) : (s[j] >= '0' && s[j] <= '9'))) {
        // Saturate: anything past U+10FFFF is U+FFFD however large.
        n = std::min<uint32_t>(n * (hex ? 16 : 10) + hexValue(s[j]), 0x110000);
        ++j;
      }
      if (j == digits) {  // "&#" or "&#x" without digits stays as written
        out += s[i++];
        continue;
      }
      if (j < s.size() && s[j] == ';') ++j;
      appendCharRef(out, n);
      i = j;
      continue;
    }
    // A name: up to 32 characters other than whitespace, '<', '&', '#' and ';'.
    size_t end = j;
    while (end < s.size() && end - j < 32 &&
           std::string_view("\t\n\f <&#;").find(s[end]) == std::string_view::npos) {
      ++end;
    }
    if (end == j) {
      out += s[i++];
      continue;
    }
    const std::string_view name = s.substr(j, end - j);
    const bool semicolon = end < s.size() && s[end] == ';';
    const size_t match_end = end + (semicolon ? 1 : 0);
    if (const Entity* e = findEntity(name); e != nullptr && (semicolon || e->legacy)) {
      appendUtf8(out, e->value);
      i = match_end;
      continue;
    }
    // Else the longest legacy entity that the name starts with (at least two characters).
    bool found = false;
    const size_t longest = semicolon ? name.size() : name.size() - 1;
    for (size_t len = longest; len >= 2 && !found; --len) {
      if (const Entity* e = findEntity(name.substr(0, len)); e != nullptr && e->legacy) {
        appendUtf8(out, e->value);
        out.append(s.substr(j + len, match_end - j - len));
        found = true;
      }
    }
    if (!found) out.append(s.substr(i, match_end - i));
    i = match_end;
  }
  return out;
}

// ---------------------------------------------------------------------------------------------

// CLIP's reversible byte -> printable code point table: printable Latin-1 bytes map to
// themselves, the other 68 to U+0100 onwards in byte order.
std::array<char32_t, 256> byteToUnicode() {
  std::array<char32_t, 256> table{};
  char32_t next = 256;
  for (int b = 0; b < 256; ++b) {
    const bool printable = (b >= '!' && b <= '~') || (b >= 0xA1 && b <= 0xAC) || b >= 0xAE;
    table[b] = printable ? static_cast<char32_t>(b) : next++;
  }
  return table;
}

struct PairHash {
  size_t operator()(const std::pair<int32_t, int32_t>& p) const {
    return std::hash<uint64_t>()((static_cast<uint64_t>(p.first) << 32) |
                                 static_cast<uint32_t>(p.second));
  }
};

}  // namespace

struct ClipTokenizer::Impl {
  std::array<std::string, 256> byte_symbol;  // UTF-8 of each byte's code point
  std::unordered_map<std::string, int32_t> encoder;
  std::vector<std::string> decoder;
  std::unordered_map<char32_t, uint8_t> unicode_to_byte;
  // Merges on symbol ids: (left, right) -> (rank, merged id).
  std::unordered_map<std::pair<int32_t, int32_t>, std::pair<int32_t, int32_t>, PairHash> merges;
  pcre2_code* pattern = nullptr;
  mutable std::mutex mutex;  // guards the cache and the match data
  mutable std::unordered_map<std::string, std::vector<int32_t>> cache;
  pcre2_match_data* match = nullptr;

  void resetCache() const {
    cache.clear();
    cache["<|startoftext|>"] = {kStartToken};
    cache["<|endoftext|>"] = {kEndToken};
  }

  ~Impl() {
    if (match != nullptr) pcre2_match_data_free(match);
    if (pattern != nullptr) pcre2_code_free(pattern);
  }

  // BPE of one pre-tokenized piece (its bytes already mapped to symbols). Ids of all
  // intermediate symbols exist because every merge's result is itself in the vocabulary.
  std::vector<int32_t> bpe(std::string_view piece) const {
    std::vector<int32_t> word;
    size_t i = 0;
    std::vector<std::string_view> symbols;
    while (i < piece.size()) {
      const size_t start = i;
      nextUtf8(piece, i);
      symbols.push_back(piece.substr(start, i - start));
    }
    for (size_t k = 0; k < symbols.size(); ++k) {
      std::string s(symbols[k]);
      if (k + 1 == symbols.size()) s += kEndOfWord;
      word.push_back(encoder.at(s));
    }
    // Merge the lowest-ranked adjacent pair, all its occurrences left to right, until none
    // is left.
    while (word.size() > 1) {
      int32_t best_rank = INT32_MAX, merged = -1;
      std::pair<int32_t, int32_t> best{};
      for (size_t k = 0; k + 1 < word.size(); ++k) {
        const auto it = merges.find({word[k], word[k + 1]});
        if (it != merges.end() && it->second.first < best_rank) {
          best_rank = it->second.first;
          merged = it->second.second;
          best = it->first;
        }
      }
      if (merged < 0) break;
      size_t out = 0;
      for (size_t k = 0; k < word.size(); ++k) {
        if (k + 1 < word.size() && word[k] == best.first && word[k + 1] == best.second) {
          word[out++] = merged;
          ++k;
        } else {
          word[out++] = word[k];
        }
      }
      word.resize(out);
    }
    return word;
  }
};

ClipTokenizer::ClipTokenizer() : impl_(std::make_unique<Impl>()) {}
ClipTokenizer::ClipTokenizer(ClipTokenizer&&) noexcept = default;
ClipTokenizer& ClipTokenizer::operator=(ClipTokenizer&&) noexcept = default;
ClipTokenizer::~ClipTokenizer() = default;

ClipTokenizer ClipTokenizer::load(const std::filesystem::path& vocab_gz) {
  const std::string where = vocab_gz.string();
  gzFile file = gzopen(where.c_str(), "rb");
  if (file == nullptr) throw Error(where, "cannot open the CLIP vocabulary");
  std::string text;
  std::array<char, 1 << 16> buffer;
  for (;;) {
    const int n = gzread(file, buffer.data(), static_cast<unsigned>(buffer.size()));
    if (n < 0) {
      gzclose(file);
      throw Error(where, "cannot read the CLIP vocabulary (not a gzip file?)");
    }
    if (n == 0) break;
    text.append(buffer.data(), static_cast<size_t>(n));
  }
  gzclose(file);

  ClipTokenizer tokenizer;
  Impl& impl = *tokenizer.impl_;
  const std::array<char32_t, 256> table = byteToUnicode();
  for (int b = 0; b < 256; ++b) {
    appendUtf8(impl.byte_symbol[b], table[b]);
    impl.unicode_to_byte[table[b]] = static_cast<uint8_t>(b);
  }
  impl.decoder.reserve(49408);
  const auto add = [&](std::string symbol) {
    impl.encoder.emplace(symbol, static_cast<int32_t>(impl.decoder.size()));
    impl.decoder.push_back(std::move(symbol));
  };
  // Byte symbols in code point order: the bytes that print as themselves, then the others.
  std::array<int, 256> by_code_point{};
  for (int b = 0; b < 256; ++b) by_code_point[b] = b;
  std::sort(by_code_point.begin(), by_code_point.end(),
            [&](int a, int b) { return table[a] < table[b]; });
  for (const int b : by_code_point) add(impl.byte_symbol[b]);
  for (const int b : by_code_point) add(impl.byte_symbol[b] + std::string(kEndOfWord));

  // Line 0 is a version header; the next kMergeCount lines are "left right".
  size_t pos = text.find('\n');
  if (pos == std::string::npos) throw Error(where, "no merges in the CLIP vocabulary");
  ++pos;
  impl.merges.reserve(kMergeCount);
  for (int32_t rank = 0; rank < kMergeCount; ++rank) {
    if (pos >= text.size()) {
      throw Error(where, "the CLIP vocabulary has " + std::to_string(rank) + " merges, expected " +
                             std::to_string(kMergeCount));
    }
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    const std::string_view line(text.data() + pos, end - pos);
    const size_t space = line.find(' ');
    if (space == 0 || space == std::string_view::npos || space + 1 == line.size() ||
        line.find(' ', space + 1) != std::string_view::npos) {
      throw Error(where, "line " + std::to_string(rank + 2) + ": expected two symbols");
    }
    const std::string left(line.substr(0, space));
    const std::string right(line.substr(space + 1));
    const auto l = impl.encoder.find(left);
    const auto r = impl.encoder.find(right);
    if (l == impl.encoder.end() || r == impl.encoder.end()) {
      throw Error(where, "line " + std::to_string(rank + 2) + ": merges an unknown symbol");
    }
    const int32_t id = static_cast<int32_t>(impl.decoder.size());
    impl.merges.emplace(std::make_pair(l->second, r->second), std::make_pair(rank, id));
    add(left + right);
    pos = end + 1;
  }
  add("<|startoftext|>");
  add("<|endoftext|>");
  if (impl.decoder.size() != 49408 || impl.encoder.size() != 49408) {
    throw Error(where, "the CLIP vocabulary has repeated symbols");
  }
  impl.resetCache();

  // CLIP's pattern. Its \s is a plain space here: the cleanup has turned all whitespace into
  // single spaces, and PCRE2's \s would also take U+180E, which CLIP's does not.
  static constexpr char kPattern[] = R"(<\|startoftext\|>|<\|endoftext\|>|'s|'t|'re|'ve|'m|'ll|'d|)"
                                     R"([\p{L}]+|[\p{N}]|[^ \p{L}\p{N}]+)";
  int error = 0;
  PCRE2_SIZE offset = 0;
  impl.pattern = pcre2_compile(reinterpret_cast<PCRE2_SPTR>(kPattern), PCRE2_ZERO_TERMINATED,
                               PCRE2_UTF | PCRE2_UCP | PCRE2_CASELESS, &error, &offset, nullptr);
  COW_ASSERT(impl.pattern != nullptr);
  pcre2_jit_compile(impl.pattern, PCRE2_JIT_COMPLETE);  // falls back to the interpreter if absent
  impl.match = pcre2_match_data_create_from_pattern(impl.pattern, nullptr);
  return tokenizer;
}

std::vector<int32_t> ClipTokenizer::encode(std::string_view raw) const {
  // CLIP's cleanup: unescape HTML twice, collapse whitespace, strip, lower-case. (CLIP also
  // runs ftfy's mojibake repair first; prompts are clean text, so that step is left out.)
  const std::string unescaped = htmlUnescape(htmlUnescape(raw));
  std::u32string decoded;
  decoded.reserve(unescaped.size());
  for (size_t i = 0; i < unescaped.size();) decoded += nextUtf8(unescaped, i);
  // Python's strip() also drops the separators U+001C..U+001F, which \s does not collapse.
  const auto strippable = [](char32_t c) { return isSpace(c) || (c >= 0x1C && c <= 0x1F); };
  size_t begin = 0, end = decoded.size();
  while (begin < end && strippable(decoded[begin])) ++begin;
  while (end > begin && strippable(decoded[end - 1])) --end;
  std::u32string chars;
  chars.reserve(end - begin);
  for (size_t i = begin; i < end; ++i) {
    if (!isSpace(decoded[i])) {
      chars += decoded[i];
    } else if (chars.back() != U' ') {
      chars += U' ';
    }
  }
  std::string text;
  text.reserve(unescaped.size() + 8);
  for (size_t i = 0; i < chars.size(); ++i) {
    if (chars[i] == 0x3A3 && isFinalSigma(chars, i)) {
      appendUtf8(text, 0x3C2);
    } else {
      appendLower(text, chars[i]);
    }
  }

  const Impl& impl = *impl_;
  std::vector<int32_t> ids;
  std::lock_guard<std::mutex> lock(impl.mutex);
  PCRE2_SIZE start = 0;
  std::string symbols;
  while (start < text.size()) {
    const int rc = pcre2_match(impl.pattern, reinterpret_cast<PCRE2_SPTR>(text.data()), text.size(),
                               start, 0, impl.match, nullptr);
    if (rc < 0) break;  // only separating spaces are left
    const PCRE2_SIZE* ov = pcre2_get_ovector_pointer(impl.match);
    const std::string piece = text.substr(ov[0], ov[1] - ov[0]);
    start = ov[1];
    auto it = impl.cache.find(piece);
    if (it == impl.cache.end()) {
      // Bounded for long runs on free text; the specials are put back.
      if (impl.cache.size() >= kMaxCachedWords) impl.resetCache();
      symbols.clear();
      for (const char byte : piece) symbols += impl.byte_symbol[static_cast<unsigned char>(byte)];
      it = impl.cache.emplace(piece, impl.bpe(symbols)).first;
    }
    ids.insert(ids.end(), it->second.begin(), it->second.end());
  }
  return ids;
}

std::vector<int32_t> ClipTokenizer::tokenize(std::string_view text, int32_t context) const {
  COW_ASSERT(context >= 2);
  const std::vector<int32_t> ids = encode(text);
  std::vector<int32_t> tokens(static_cast<size_t>(context), 0);
  tokens[0] = kStartToken;
  const size_t n = std::min(ids.size(), static_cast<size_t>(context - 2));
  std::copy_n(ids.begin(), n, tokens.begin() + 1);
  tokens[n + 1] = kEndToken;
  return tokens;
}

std::string ClipTokenizer::decode(std::span<const int32_t> ids) const {
  const Impl& impl = *impl_;
  std::string symbols;
  // The end token ends the text (padding follows it); id 0 elsewhere is "!".
  for (const int32_t id : ids) {
    if (id == kEndToken) break;
    if (id < 0 || id >= kStartToken) continue;
    symbols += impl.decoder[static_cast<size_t>(id)];
  }
  // Each "</w>" ends a word; every other code point is one byte of the text.
  std::string out;
  for (size_t i = 0; i < symbols.size();) {
    if (symbols.compare(i, kEndOfWord.size(), kEndOfWord) == 0) {
      out += ' ';
      i += kEndOfWord.size();
      continue;
    }
    const char32_t c = nextUtf8(symbols, i);
    const auto it = impl.unicode_to_byte.find(c);
    if (it != impl.unicode_to_byte.end()) out += static_cast<char>(it->second);
  }
  const size_t first = out.find_first_not_of(' ');
  if (first == std::string::npos) return {};
  return out.substr(first, out.find_last_not_of(' ') - first + 1);
}

}  // namespace cow::nn

#include "line_protocol.h"

namespace lasersnap_fw {

namespace {
bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }
const char* SkipBlanks(const char* p) {
  while (*p != '\0' && IsBlank(*p)) ++p;
  return p;
}
bool OnlyBlanks(const char* p) { return *SkipBlanks(p) == '\0'; }
}  // namespace

const char* SplitCommand(const char* line, char* word, unsigned word_size) {
  const char* p = SkipBlanks(line);
  unsigned n = 0;
  while (*p != '\0' && !IsBlank(*p)) {
    char c = *p++;
    if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
    if (n + 1 < word_size) word[n++] = c;
  }
  word[n] = '\0';
  return SkipBlanks(p);
}

bool ParseUnsigned(const char* text, uint32_t max_value, uint32_t* value) {
  const char* p = SkipBlanks(text);
  if (*p < '0' || *p > '9') return false;
  uint32_t v = 0;
  while (*p >= '0' && *p <= '9') {
    const uint32_t digit = static_cast<uint32_t>(*p - '0');
    if (v > (max_value - digit) / 10) return false;
    v = v * 10 + digit;
    ++p;
  }
  if (!OnlyBlanks(p)) return false;
  *value = v;
  return true;
}

bool ParseMilli(const char* text, int32_t* milli) {
  const char* p = SkipBlanks(text);
  bool negative = false;
  if (*p == '-' || *p == '+') negative = (*p++ == '-');
  if ((*p < '0' || *p > '9') && *p != '.') return false;
  int32_t whole = 0;
  bool any_digit = false;
  while (*p >= '0' && *p <= '9') {
    whole = whole * 10 + (*p++ - '0');
    any_digit = true;
    if (whole > 2000000 / 1000) return false;
  }
  int32_t frac = 0;
  int frac_digits = 0;
  if (*p == '.') {
    ++p;
    while (*p >= '0' && *p <= '9') {
      if (frac_digits < 3) {
        frac = frac * 10 + (*p - '0');
        ++frac_digits;
      }
      ++p;
      any_digit = true;
    }
  }
  if (!any_digit || !OnlyBlanks(p)) return false;
  while (frac_digits < 3) {
    frac *= 10;
    ++frac_digits;
  }
  const int32_t v = whole * 1000 + frac;
  *milli = negative ? -v : v;
  return true;
}

bool StringsEqual(const char* a, const char* b) {
  while (*a != '\0' && *a == *b) {
    ++a;
    ++b;
  }
  return *a == *b;
}

}  // namespace lasersnap_fw

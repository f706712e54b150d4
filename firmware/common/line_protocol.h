// Small helpers shared by the firmware line protocols (raster and turntable controllers):
// upper-casing a command word, parsing unsigned numbers. No standard library, no heap.
#pragma once

#include <stdint.h>

namespace lasersnap_fw {

// Copies the first whitespace-separated word of `line` into `word` (upper-cased, at most
// word_size - 1 chars) and returns a pointer to the rest of the line (leading blanks skipped).
const char* SplitCommand(const char* line, char* word, unsigned word_size);

// Parses a non-negative decimal integer that ends the string (trailing blanks allowed).
// Returns false for empty text, other characters, or a value above max_value.
bool ParseUnsigned(const char* text, uint32_t max_value, uint32_t* value);

// Parses a signed decimal number with up to 3 fraction digits into thousandths
// ("-12.5" -> -12500). Returns false for malformed text or |value| > 2,000,000.
bool ParseMilli(const char* text, int32_t* milli);

bool StringsEqual(const char* a, const char* b);

}  // namespace lasersnap_fw

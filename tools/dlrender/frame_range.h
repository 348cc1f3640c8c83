#pragma once
// Frame ranges and output patterns as farm tools write them (OpenCue, Deadline, Nuke):
// "1-48", "1-48x4", "1,5,10-20"; "out/shot.####.exr" (four '#': zero-padded to 4 digits) or
// "out/shot.%04d.exr".

#include <string>
#include <vector>

namespace dlrender {

// Bounds checked before anything is allocated: a range of more frames than a farm would ever
// give one process, and a frame number wider than any file name needs, are typing mistakes.
constexpr long long kMaxFrames = 1000000;
constexpr std::size_t kMaxFrameWidth = 32;

// The frames of `spec` in the order given, without repeats. Throws std::invalid_argument with a
// message naming the spec and the part that is wrong; ':' is refused as ambiguous, and so is a
// range of more than kMaxFrames frames (counted before any is listed).
std::vector<int> parse_frame_range(const std::string& spec);

// Whether `pattern` holds a frame number placeholder (a run of '#', or %d / %0Nd).
bool has_frame_placeholder(const std::string& pattern);

// Throws std::invalid_argument if the placeholder of `pattern` is wider than kMaxFrameWidth.
void check_frame_pattern(const std::string& pattern);

// `pattern` with its placeholder replaced by `frame`, zero-padded to the placeholder's width
// (check_frame_pattern first: a wider one throws std::invalid_argument).
std::string expand_frame_pattern(const std::string& pattern, int frame);

}  // namespace dlrender

#include "fringe/io/float_tiff.h"

#include "fringe/core/error.h"
#include "fringe/io/file_util.h"

#include <opencv2/imgcodecs.hpp>

#include <vector>

namespace fringe::io_internal {
namespace {

// Reverses the channel order of a 3-channel map (x, y, z) <-> (z, y, x).
cv::Mat ReverseChannels(const cv::Mat& map) {
  cv::Mat out(map.size(), map.type());
  const int from_to[] = {0, 2, 1, 1, 2, 0};
  cv::mixChannels(&map, 1, &out, 1, from_to, 3);
  return out;
}

}  // namespace

void WriteFloatTiff(const cv::Mat& map, const std::filesystem::path& path) {
  if (map.empty() || map.depth() != CV_32F || map.channels() < 1 || map.channels() > 3) {
    FRINGE_THROW(InvalidArgumentError)
        << path.string() << ": expected a non-empty CV_32FC1/C2/C3 map (got "
        << (map.empty() ? std::string("an empty map") : cv::typeToString(map.type())) << ")";
  }
  cv::Mat to_write;
  if (map.channels() == 1) {
    to_write = map;
  } else if (map.channels() == 2) {
    // OpenCV reverses 3 channels on disk; give it (0, c1, c0) to store (c0, c1, 0).
    cv::Mat three(map.size(), CV_32FC3);
    const int from_to[] = {0, 2, 1, 1};
    cv::mixChannels(&map, 1, &three, 1, from_to, 2);
    cv::Mat zero(map.size(), CV_32FC1, cv::Scalar(0));
    const int zero_to[] = {0, 0};
    cv::mixChannels(&zero, 1, &three, 1, zero_to, 1);
    to_write = three;
  } else {
    to_write = ReverseChannels(map);
  }
  const std::vector<int> params = {cv::IMWRITE_TIFF_COMPRESSION, 1 /* COMPRESSION_NONE */};
  bool ok = false;
  try {
    ok = cv::imwrite(path.string(), to_write, params);
  } catch (const cv::Exception& e) {
    FRINGE_THROW(IoError) << path.string() << ": cannot write TIFF: " << e.what();
  }
  if (!ok) FRINGE_THROW(IoError) << path.string() << ": cannot write TIFF";
}

cv::Mat ReadFloatTiff(const std::filesystem::path& path, int channels, const std::string& what) {
  const std::string file = path.string();
  const std::string bytes = ReadWholeFile(path, file, "a TIFF file");
  cv::Mat raw;
  try {
    if (!bytes.empty()) {
      raw = cv::imdecode(
          cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data())),
          cv::IMREAD_UNCHANGED);
    }
  } catch (const cv::Exception&) {
    raw.release();
  }
  if (raw.empty()) {
    FRINGE_THROW(FormatError) << file << ": not a decodable TIFF image (expected " << what << ")";
  }
  const int file_channels = channels == 2 ? 3 : channels;
  if (raw.depth() != CV_32F || raw.channels() != file_channels) {
    FRINGE_THROW(FormatError) << file << ": " << raw.channels() << "-channel "
                              << cv::depthToString(raw.depth()) << " image, expected "
                              << file_channels << "-channel 32-bit float (" << what << ")";
  }
  if (channels == 1) return raw;
  cv::Mat out(raw.size(), CV_32FC(channels));
  if (channels == 2) {
    const int from_to[] = {2, 0, 1, 1};  // disk (c0, c1, 0) arrives as (0, c1, c0)
    cv::mixChannels(&raw, 1, &out, 1, from_to, 2);
  } else {
    const int from_to[] = {0, 2, 1, 1, 2, 0};
    cv::mixChannels(&raw, 1, &out, 1, from_to, 3);
  }
  return out;
}

}  // namespace fringe::io_internal

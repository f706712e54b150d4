// Image reading/writing with the error conventions of SPEC section 4.
#include <gtest/gtest.h>

#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "../test_util.h"
#include "lasersnap/core/error.h"
#include "lasersnap/io/image_io.h"

namespace lasersnap {
namespace {
namespace fs = std::filesystem;

void ExpectBadInput(const fs::path& path, const std::string& part) {
  try {
    ReadImageBgr(path, "--laser");
    ADD_FAILURE() << path << " accepted";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_EQ(msg.rfind("--laser: ", 0), 0u) << msg;
    EXPECT_NE(msg.find(path.string()), std::string::npos) << msg;
    EXPECT_NE(msg.find(part), std::string::npos) << msg;
  }
}

TEST(ImageIo, ReadsColourAndConvertsGreyTo3Channels) {
  test::ScratchDir dir("img");
  cv::Mat colour(30, 40, CV_8UC3);
  cv::randu(colour, 0, 255);
  ASSERT_TRUE(cv::imwrite((dir / "c.png").string(), colour));
  const cv::Mat c = ReadImageBgr(dir / "c.png", "--texture");
  ASSERT_EQ(c.type(), CV_8UC3);
  EXPECT_EQ(cv::norm(c, colour, cv::NORM_INF), 0.0);

  cv::Mat grey(30, 40, CV_8UC1);
  cv::randu(grey, 0, 255);
  ASSERT_TRUE(cv::imwrite((dir / "g.png").string(), grey));
  const cv::Mat g = ReadImageBgr(dir / "g.png", "--laser");
  ASSERT_EQ(g.type(), CV_8UC3);
  std::vector<cv::Mat> channels;
  cv::split(g, channels);
  for (const cv::Mat& ch : channels) EXPECT_EQ(cv::norm(ch, grey, cv::NORM_INF), 0.0);

  cv::Mat deep(30, 40, CV_16UC1, cv::Scalar(256 * 200));
  ASSERT_TRUE(cv::imwrite((dir / "d.png").string(), deep));
  const cv::Mat d = ReadImageBgr(dir / "d.png", "--laser");
  ASSERT_EQ(d.type(), CV_8UC3);
  EXPECT_EQ(d.at<cv::Vec3b>(5, 5), cv::Vec3b(200, 200, 200));
}

TEST(ImageIo, RefusesMissingUnreadableAndNonImages) {
  test::ScratchDir dir("img_bad");
  ExpectBadInput(dir / "missing.jpg", "does not exist");
  ExpectBadInput(dir.path(), "is a folder");
  std::ofstream(dir / "text.png") << "this is not a PNG\n";
  ExpectBadInput(dir / "text.png", "not a readable image");
  std::ofstream(dir / "empty.jpg");
  ExpectBadInput(dir / "empty.jpg", "not a readable image");
}

TEST(ImageIo, WriteIsAtomic) {
  test::ScratchDir dir("img_write");
  const cv::Mat image(10, 12, CV_8UC3, cv::Scalar(1, 2, 3));
  WriteImageAtomically(image, dir / "a.png");
  EXPECT_EQ(cv::norm(cv::imread((dir / "a.png").string()), image, cv::NORM_INF), 0.0);
  const std::string before = test::ReadWholeFile(dir / "a.png");
  EXPECT_THROW(WriteImageAtomically(cv::Mat(), dir / "a.png"), Error);
  EXPECT_THROW(WriteImageAtomically(image, dir / "a.unknown_format"), Error);
  EXPECT_EQ(test::ReadWholeFile(dir / "a.png"), before);
  EXPECT_FALSE(fs::exists(dir / "a.unknown_format"));
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir.path())) n += e.is_regular_file();
  EXPECT_EQ(n, 1);
}

}  // namespace
}  // namespace lasersnap

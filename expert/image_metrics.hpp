// Image comparison metrics used to judge the re-sliced preview against a reference image.
#pragma once

#include <opencv2/core.hpp>

namespace vhmmt::expert {

/// Zero-mean normalised cross-correlation of two single-channel images of equal size, over the
/// pixels where `mask` is non-zero (an empty cv::Mat means all pixels). Any depth is accepted
/// (converted to double). Returns a value in [-1, 1]; 0 when fewer than 2 pixels are selected or
/// either image is constant over the selection. Throws std::invalid_argument on a size/channel
/// mismatch, naming the sizes.
double normalizedCrossCorrelation(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask);

/// Mean absolute difference over the mask (same conventions as above), in grey levels.
double meanAbsoluteDifference(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask);

}  // namespace vhmmt::expert

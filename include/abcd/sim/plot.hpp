// The seed's figures 4 and 5 drawn by gnuplot from the runs' traces.
#pragma once

#include <string>

#include "abcd/sim/report.hpp"

namespace abcd::sim {

// Writes a PNG with the seed's figure 4 (level and switching points, switch states, output
// with μ and δ) on the left and figure 5 (power and accumulated energy of every controller)
// on the right. Needs traced runs. Throws std::runtime_error when gnuplot fails.
void plot_comparison(const Comparison& comparison, const std::string& png_path);

}  // namespace abcd::sim

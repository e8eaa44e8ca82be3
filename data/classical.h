#pragma once
// Classical optical-flow baselines through OpenCV, run on the same pairs as the network
// (docs/INFERENCE.md): DIS (ultrafast / fast / medium presets), Farneback, and where the
// opencv-contrib optflow module was found at configure time (OCCFLOW_HAVE_OPTFLOW),
// DeepFlow and TV-L1. Every method sees the frames as grey 8-bit (OpenCV's RGB->grey
// weights, rounded), which is what these implementations are tuned for.
#include <string>
#include <vector>

#include "data/types.h"

namespace occ::data {

// Names accepted by classical_flow: dis (= dis-medium), dis-ultrafast, dis-fast,
// dis-medium, farneback, deepflow, tvl1.
std::vector<std::string> classical_methods();
bool is_classical_method(const std::string& name);
// False for deepflow / tvl1 when this build has no optflow module; true for the rest.
bool classical_method_available(const std::string& name);
// Why a method is unavailable (empty when it is available).
std::string classical_unavailable_reason(const std::string& name);

// Forward flow frame 1 -> frame 2 (all pixels valid). Throws std::invalid_argument for an
// unknown or unavailable method, or frames of different sizes.
FlowField classical_flow(const std::string& method, const Image& img1, const Image& img2);

}  // namespace occ::data

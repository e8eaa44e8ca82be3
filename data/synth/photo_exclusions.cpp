#include "data/synth/photo_exclusions.h"

#include <array>

namespace occ::data::synth {
namespace {

constexpr std::array<ExcludedImage, 33> kAll = {{
    // ../shared/data (README: Middlebury, Sintel, KITTI 2012/2015, Flying Chairs, mmflow).
    {"ecac93ae17aefb46a0b3043923faf230bce6677ab71a11fb4fa0f900091c7f50",
     "shared flyingchairs/0000000-img0.ppm"},
    {"840c7340e2bf1ef1d1c55678feb18e8022e2f0e5e3ee12bcf1e35d4c9d3adf54",
     "shared flyingchairs/0000000-img1.ppm"},
    {"988f7537ac280938519e4732ffd13b3112ce6b7802183e2ae1d632d47154cc9d",
     "shared kitti2012 colored_0/000045_10.png"},
    {"e03009ab65804ed6ea4ce58ed348f4e317ff6cdc2ce7aa68a81b8d9c867155c7",
     "shared kitti2012 colored_0/000045_11.png"},
    {"a96d4e414e5d4d337b8139fd1699265415dd5307946d032e31372012d19025be",
     "shared kitti2012 flow_noc/000045_10.png"},
    {"c5f5c9c712173fc7979f96bc91bbfa241e3734dfba66c3bdea461f266427de82",
     "shared kitti2015 flow_noc/000010_10.png"},
    {"56c3910c23938b0994828974e21a7d29f376265a0d3a79978f70a048c327ea4d",
     "shared kitti2015 flow_occ/000010_10.png"},
    {"147613961385fcdd01481397a795f31a8fe7f84b96edaf675253695d42ea547e",
     "shared kitti2015 image_2/000010_10.png"},
    {"24aa917e0d0111414a77db1f34bf3f953d3fd50aaefdf91df24bb02694eaa16d",
     "shared kitti2015 image_2/000010_11.png"},
    {"5ce0af3e00b80c5fb8a9b85ceae2e51b454839a2a89a47633f0f3885982c505f",
     "shared middlebury Dimetrodon/frame10.png"},
    {"7174b407aee61b6eec3d83c5111ea2f77eea41e58bbd48592e6d87600ad8e49b",
     "shared middlebury Dimetrodon/frame11.png"},
    {"eb312435369dac9efcc92f7e098edbd9ed8d7e6dfede8b3b4d8e3702cd80b796",
     "shared middlebury RubberWhale/frame10.png (= opencv-doc rubberwhale1.png)"},
    {"ee309a00d47b837b322ea5d9128775e0c46869b8014376286ba316a073d293ac",
     "shared middlebury RubberWhale/frame11.png (= opencv-doc rubberwhale2.png)"},
    {"05e06bcb2852be105de0c8f214dce1ff3b91050a7c4aa39e458b2b45d8c27493",
     "shared mmflow_testdata/0000000-img_0.png"},
    {"d72a213b2531f47253069dc6e7d5a8ab6e265e18982ff0414f47284856f01509",
     "shared mmflow_testdata/0000000-img_1.png"},
    {"43310eb846f1b6a555e40f54cb09ae88ffa3ce6194011041d64fd0f2a14cfb24",
     "shared mmflow_testdata/0000000-occ_01.png"},
    {"565631bda1379a97e100dc8acfcd06c0b21205651b9bccd4bba3e653727eb008",
     "shared mmflow_testdata/0000000-occ_10.png"},
    {"fcd1a46256a141a50ddbda3c72e196ad4a2cffe795253f2f6ae2bfc50ede326b",
     "shared mmflow_testdata/00001_img1.ppm"},
    {"9b652769b1b93f6ac2d7e5d685e3b9f98d99a11edeff97f712bb2f045e2c39b0",
     "shared mmflow_testdata/00001_img2.ppm"},
    {"a9f365ad757aa76355f3c7f0492d7ceeccf8cab99aed1b0de9b43ed3a76a9416",
     "shared mmflow_testdata/sparse_flow.png"},
    {"696d7261474752aeef2e5eea1a6d06e62435c7e2b5f819b894f873d4e94011bd",
     "shared sintel clean/alley_1/frame_0002.png"},
    {"b7bacfec2d66dfc1be8e8f7ca896e9ba1ff882188ca1a9c3cfe5c59e6671ae68",
     "shared sintel clean/alley_1/frame_0003.png"},
    {"74f0b42bb0d8e6330ead4a3251d4a51856f0378671bbbec1bf3c67c8184438fd",
     "shared sintel final/alley_1/frame_0002.png"},
    {"0551b851f15e08cee2ecb8ff75f0db6de273d1147c64e43268dd6e5db1b1326a",
     "shared sintel final/alley_1/frame_0003.png"},
    {"9a002f5b66a24d36ae83f5ee544f3247ea7ecdfb4aee02f28bafae8daefdcfb7",
     "shared sintel invalid/alley_1/frame_0002.png"},
    {"5686bbf51f771256565d2ac5e9919446a5f41d40a1afd7813075dbe87db39ead",
     "shared sintel occlusions/alley_1/frame_0002.png"},
    // Benchmark frames inside Debian packages (shared/REAL_DATA.md).
    {"cce5736808efe80d9f04b118dbb978c344d4345672b332718c3e039a3eeb8eee",
     "opencv-doc aloeL.jpg (Middlebury stereo)"},
    {"9b23100df31a846bc6e6a6545563b2b4120b948c9835c7d36cde00af77f4503e",
     "opencv-doc aloeR.jpg (Middlebury stereo)"},
    {"39ce4f3cb48d797d1091c5152f93361d8104298c337f8a1c134d87dda3442c04",
     "opencv-doc aloeGT.png (Middlebury stereo)"},
    {"ba06f6701f7260998b430c39b6557f775497e6ce7b1a74f0b7ea6af371bf54a6",
     "opencv-doc basketball1.png (Middlebury flow)"},
    {"b3047772e0dc6c9d83c26f64894ca1a897f799f855c5574ac24b2ef934c2978e",
     "opencv-doc basketball2.png (Middlebury flow)"},
    {"db18e9c4157617403c3537a6ba355dfeafe9a7eabb6b9b94cb33f6525dd49179",
     "python3-skimage motorcycle_left.png (Middlebury 2014 stereo)"},
    {"5fc913ae870e42a4b662314bc904d1786bcad8e2f0b9b67dba5a229406357797",
     "python3-skimage motorcycle_right.png (Middlebury 2014 stereo)"},
}};

}  // namespace

std::span<const ExcludedImage> excluded_images() {
  return kAll;
}

const ExcludedImage* find_excluded(const std::string& sha256) {
  for (const ExcludedImage& e : kAll)
    if (sha256 == e.sha256) return &e;
  return nullptr;
}

}  // namespace occ::data::synth

#include "net/layout.h"

#include <fmt/format.h>

namespace occ::net {
namespace {

void dense_and_context(std::vector<ConvSpec>& out, const std::string& prefix, int cin,
                       const std::vector<int>& est, const std::vector<int>& ctx,
                       const std::vector<int>& dil, const std::string& module) {
  int c = cin;
  for (size_t t = 0; t < est.size(); ++t) {
    out.push_back({fmt::format("{}estimator.{}", prefix, t), module, c, est[t], 3, 1, 1, true});
    c += est[t];
  }
  out.push_back({prefix + "estimator.predict", module, c, 2, 3, 1, 1, false});
  int x = c + 2;  // cat(x5, U0)
  for (size_t t = 0; t < ctx.size(); ++t) {
    out.push_back({fmt::format("{}context.{}", prefix, t), module, x, ctx[t], 3, 1, dil[t], true});
    x = ctx[t];
  }
  out.push_back({prefix + "context.predict", module, x, 2, 3, 1, 1, false});
}

}  // namespace

std::vector<ConvSpec> conv_specs(const ModelConfig& c) {
  std::vector<ConvSpec> out;
  int prev = 3;
  for (int l = 0; l < 6; ++l) {
    int ch = c.pyramid_channels[l];
    out.push_back({fmt::format("pyramid.{}.0", l), "pyramid", prev, ch, 3, 2, 1, true});
    out.push_back({fmt::format("pyramid.{}.1", l), "pyramid", ch, ch, 3, 1, 1, true});
    prev = ch;
  }
  for (int i = 0; i < 5; ++i)
    out.push_back(
        {fmt::format("reduce.{}", i), "reduce", c.pyramid_channels[5 - i], c.nc, 1, 1, 1, true});
  std::vector<ConvSpec> dec;
  dense_and_context(out, "", c.estimator_in(), c.estimator_widths, c.context_widths,
                    c.context_dilations, "backbone");
  for (auto& s : out)
    if (s.module == "backbone")
      s.module = s.name.rfind("estimator", 0) == 0 ? "estimator" : "context";
  int e0 = c.appflow_encoder[0], e1 = c.appflow_encoder[1];
  out.push_back({"appflow.encoder.0", "appflow", c.appflow_in(), e0, 3, 1, 1, true});
  out.push_back({"appflow.encoder.1", "appflow", e0, e0, 3, 1, 1, true});
  out.push_back({"appflow.encoder.2", "appflow", e0, e1, 3, 2, 1, true});
  out.push_back({"appflow.encoder.3", "appflow", e1, e1, 3, 1, 1, true});
  out.push_back({"appflow.reduce.0", "appflow", e0, 32, 1, 1, 1, true});
  out.push_back({"appflow.reduce.1", "appflow", e1, 32, 1, 1, 1, true});
  dense_and_context(out, "appflow.", c.appflow_estimator_in(), c.appflow_estimator,
                    c.appflow_context, c.context_dilations, "appflow");
  return out;
}

std::vector<ModuleCount> parameter_counts(const ModelConfig& c) {
  std::vector<ModuleCount> m = {
      {"pyramid", 0}, {"reduce", 0}, {"estimator", 0}, {"context", 0}, {"appflow", 0}};
  for (const auto& s : conv_specs(c))
    for (auto& x : m)
      if (x.module == s.module) x.params += s.params();
  return m;
}

int64_t total_parameters(const ModelConfig& c) {
  int64_t t = 0;
  for (const auto& m : parameter_counts(c)) t += m.params;
  return t;
}

double forward_gflop(const ModelConfig& c, int h, int w, const CostOptions& opt) {
  h = (h + 63) / 64 * 64;
  w = (w + 63) / 64 * 64;
  auto specs = conv_specs(c);
  auto find = [&](const std::string& n) -> const ConvSpec& {
    for (const auto& s : specs)
      if (s.name == n) return s;
    throw std::logic_error("no conv " + n);
  };
  auto conv = [](const ConvSpec& s, double oh, double ow) {
    return 2.0 * s.cin * s.cout * s.k * s.k * oh * ow;
  };
  double f = 0;
  // Pyramid on both frames.
  for (int l = 0; l < 6; ++l) {
    double oh = h >> (l + 1), ow = w >> (l + 1);
    f += 2 * (conv(find(fmt::format("pyramid.{}.0", l)), oh, ow) +
              conv(find(fmt::format("pyramid.{}.1", l)), oh, ow));
  }
  auto appflow = [&](double lh, double lw) {
    double a = 0, hh = (lh + 1) / 2, hw = (lw + 1) / 2;
    hh = double(int(hh));
    hw = double(int(hw));
    a += conv(find("appflow.encoder.0"), lh, lw) + conv(find("appflow.encoder.1"), lh, lw);
    a += conv(find("appflow.encoder.2"), hh, hw) + conv(find("appflow.encoder.3"), hh, hw);
    a += conv(find("appflow.reduce.0"), lh, lw) + conv(find("appflow.reduce.1"), hh, hw);
    for (const auto& s : specs)
      if (s.name.rfind("appflow.estimator", 0) == 0 || s.name.rfind("appflow.context", 0) == 0)
        a += conv(s, lh, lw) + conv(s, hh, hw);
    return a;
  };
  for (int i = 0; i < 5; ++i) {
    int l = 6 - i;
    double lh = h >> l, lw = w >> l;
    double d = conv(find(fmt::format("reduce.{}", i)), lh, lw);
    d += 2.0 * c.corr_channels() * c.pyramid_channels[l - 1] * lh * lw;
    for (const auto& s : specs)
      if (s.module == "estimator" || s.module == "context") d += conv(s, lh, lw);
    if (opt.refine) d += appflow(lh, lw);
    f += 2 * d;  // both directions
  }
  if (opt.refine && c.final_refine) f += 2 * appflow(h, w);
  return f / 1e9;
}

}  // namespace occ::net

#include "train/batch_sums.h"

#include "loss/kernels.h"

namespace occ::train {

GlobalLoss exchange_batch_sums(dist::Communicator& comm, Graph& g, const BatchSumTensors& t,
                               const loss::Lambdas& lambdas) {
  constexpr int kN = loss::kernels::kNormFloats;
  // This rank's block: each term's [normaliser f, b, numerator f, b], then smooth, in_frame.
  std::vector<double> mine;
  for (const auto& name : t.norms)
    for (float v : g.read(name)) mine.push_back(v);
  mine.push_back(g.read(t.smooth)[0]);
  mine.push_back(t.in_frame.empty() ? 0.0 : double(g.read(t.in_frame)[0]));
  const std::vector<double> all = comm.all_gather(mine);
  const size_t block = mine.size();
  const int R = comm.size();

  GlobalLoss out;
  for (size_t k = 0; k < t.norms.size(); ++k) {
    double den[2] = {0, 0}, num[2] = {0, 0};
    for (int r = 0; r < R; ++r) {  // rank order: the same sums on every rank
      const double* b = &all[size_t(r) * block + k * kN];
      for (int d = 0; d < 2; ++d) {
        den[d] += b[d] - 1e-6;  // each rank's normaliser is its sum w + 1e-6
        num[d] += b[2 + d];
      }
    }
    std::vector<float> norm(kN);
    double term = 0;
    for (int d = 0; d < 2; ++d) {
      norm[size_t(d)] = float(den[d] + 1e-6);
      norm[size_t(2 + d)] = float(num[d]);
      term += num[d] / double(norm[size_t(d)]);
    }
    g.upload(t.norms[k], norm);
    if (k == 0)
      out.photo = term;
    else if (k == 1)
      out.census = term;
    else if (k < t.multiscale_from)
      out.inpaint += term;
    else
      out.multiscale += ((k - t.multiscale_from) % 2 == 0 ? lambdas.photo : lambdas.census) * term;
  }
  double smooth = 0, in_frame = 0;
  for (int r = 0; r < R; ++r) {
    smooth += all[size_t(r) * block + block - 2];
    in_frame += all[size_t(r) * block + block - 1];
  }
  out.smooth = smooth / R;  // equal shards: the global mean is the mean of the ranks' means
  if (!t.in_frame.empty()) out.in_frame = in_frame / R;
  out.total = lambdas.photo * out.photo + lambdas.census * out.census +
              lambdas.smooth * out.smooth + lambdas.inpaint * out.inpaint +
              lambdas.multiscale * out.multiscale;
  return out;
}

}  // namespace occ::train

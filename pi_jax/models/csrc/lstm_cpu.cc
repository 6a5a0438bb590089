// The LSTM's two recurrent loops as XLA FFI handlers for the CPU.
//
// `pi_jax/models/lstm.py` computes the input projection, the input kernel's gradient
// and the input's gradient with XLA (one matrix product over all steps each);
// what is left is the sequential part, one step after another, which XLA's CPU
// backend runs as about 20 small kernels per step. Here each loop is one call,
// the backward one followed by the recurrent kernel's and the bias's gradients.
//
// The arithmetic is that of `pi_jax/models/lstm.py`'s `_xla_recurrent_forward` and
// `_xla_recurrent_backward` (gate order i, f, g, o):
//
//   z  = z_input + h W_h       i, f, o = sigmoid(z_i, z_f, z_o), g = tanh(z_g)
//   c' = f c + i g             h' = o tanh(c')
//
// with c and h zeroed where an episode starts. sigmoid and tanh are computed
// from one exp (`exp_approx`: within 1 ulp over [-87, 88]; tanh and sigmoid
// within 2e-7 absolute), so results agree with
// XLA's to about 1e-7, not bit for bit.
//
// Shapes (any leading dimensions are independent problems, e.g. seeds under
// `jax.vmap`; every operand has them, as `vmap_method="broadcast_all"` gives):
//   forward:  z_input [T, B, 4H], hidden_kernel [H, 4H], c0, h0 [B, H], starts [T, B]
//             -> c_last, h_last [B, H], hs [T, B, H], and the backward pass's
//                residuals c_prev, h_prev, i, f, g, o, tanh_c, each [T, B, H]
//   backward: hidden_kernel [H, 4H], starts [T, B], dhs [T, B, H],
//             dc_last, dh_last [B, H], the seven residuals
//             -> dc_first, dh_first [B, H], dz [T, B, 4H], and the gradients of
//                the recurrent kernel [H, 4H] and of the bias [4H]

#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "xla/ffi/api/ffi.h"

namespace ffi = xla::ffi;

namespace {

using F32 = ffi::Buffer<ffi::F32>;
using Pred = ffi::Buffer<ffi::PRED>;
using F32Out = ffi::ResultBuffer<ffi::F32>;

constexpr int kResiduals = 7;  // c_prev, h_prev, i, f, g, o, tanh_c

// exp(x) for x in [-87, 88] (clamped outside): Cephes' expf, range reduction
// by ln 2 and a degree-6 polynomial, written so that loops over it vectorise.
static inline float exp_approx(float x) {
  // Plain comparisons and no floor() or fmin(): GCC vectorises those only under -ffast-math.
  x = x < -87.0f ? -87.0f : x;
  x = x > 88.0f ? 88.0f : x;
  const float round = 12582912.0f;  // 1.5 * 2^23: adding and subtracting it rounds to an integer
  const float n = (x * 1.44269504088896341f + round) - round;
  float r = x - n * 0.693359375f;
  r = r - n * -2.12194440e-4f;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * r * r + r + 1.0f;
  const int32_t exponent_bits = (static_cast<int32_t>(n) + 127) << 23;  // 2^n
  return p * __builtin_bit_cast(float, exponent_bits);
}

static inline float sigmoid(float x) { return 1.0f / (1.0f + exp_approx(-x)); }

static inline float tanh_approx(float x) {
  // Near 0, 1 - 2 / (1 + e^2x) cancels; its series is exact to float there.
  const float x2 = x * x;
  const float series = x * (1.0f + x2 * (-1.0f / 3.0f + x2 * (2.0f / 15.0f)));
  const float wide = 1.0f - 2.0f / (1.0f + exp_approx(2.0f * x));
  return std::fabs(x) < 0.0625f ? series : wide;
}

// One step's gates for one sequence: from z = z_input + h W_h (as two parts),
// updates (c, h) [H] in place and writes the step's residuals.
static void GatesStep(int64_t H, const float* __restrict z_input, const float* __restrict z_rec,
                      float* __restrict c, float* __restrict h, float* __restrict c_prev,
                      float* __restrict h_prev, float* __restrict gate_i, float* __restrict gate_f,
                      float* __restrict gate_g, float* __restrict gate_o, float* __restrict tanh_c) {
#pragma omp simd
  for (int64_t j = 0; j < H; ++j) {
    const float i = sigmoid(z_input[j] + z_rec[j]);
    const float f = sigmoid(z_input[H + j] + z_rec[H + j]);
    const float g = tanh_approx(z_input[2 * H + j] + z_rec[2 * H + j]);
    const float o = sigmoid(z_input[3 * H + j] + z_rec[3 * H + j]);
    const float new_c = f * c[j] + i * g;
    const float tanh_new_c = tanh_approx(new_c);
    c_prev[j] = c[j];
    h_prev[j] = h[j];
    gate_i[j] = i;
    gate_f[j] = f;
    gate_g[j] = g;
    gate_o[j] = o;
    tanh_c[j] = tanh_new_c;
    c[j] = new_c;
    h[j] = o * tanh_new_c;
  }
}

// One step of the backward loop for one sequence: adds the step's output cotangent to dh,
// writes dz [4H] and replaces dc by the cotangent of the previous step's c.
static void GatesGradient(int64_t H, const float* __restrict c_prev, const float* __restrict gate_i,
                          const float* __restrict gate_f, const float* __restrict gate_g,
                          const float* __restrict gate_o, const float* __restrict tanh_c,
                          const float* __restrict dh_out, float* __restrict dc,
                          const float* __restrict dh, float* __restrict dz) {
#pragma omp simd
  for (int64_t j = 0; j < H; ++j) {
    const float i = gate_i[j], f = gate_f[j], g = gate_g[j], o = gate_o[j], tc = tanh_c[j];
    const float dh_j = dh[j] + dh_out[j];
    const float dc_j = dc[j] + dh_j * o * (1.0f - tc * tc);
    dz[j] = dc_j * g * i * (1.0f - i);
    dz[H + j] = dc_j * c_prev[j] * f * (1.0f - f);
    dz[2 * H + j] = dc_j * i * (1.0f - g * g);
    dz[3 * H + j] = dh_j * tc * o * (1.0f - o);
    dc[j] = dc_j * f;
  }
}

// The target's own float vector: 16 lanes with AVX-512, 8 with AVX, 4 otherwise (SSE, NEON). A
// vector wider than the registers is legal C++ for GCC, but it is kept in memory: with 16 lanes
// on an AVX2 machine every accumulator went through the stack and the loops ran 5x slower.
// Loads and stores go through memcpy, so no alignment is assumed.
#if defined(__AVX512F__)
constexpr int64_t kLanes = 16;
#elif defined(__AVX__)
constexpr int64_t kLanes = 8;
#else
constexpr int64_t kLanes = 4;
#endif
typedef float Vec __attribute__((vector_size(kLanes * sizeof(float))));

// How each sum below is split and ordered does not depend on kLanes: every output element is
// computed with the same operations in the same order on every vector width (only the tiling
// into registers differs), so results do not depend on which of these a machine has.
constexpr int kAccumulators = 8;  // vectors of running sums per tile: enough to hide the FMA latency

static inline Vec Load(const float* p) {
  Vec v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}

static inline void Store(float* p, Vec v) { std::memcpy(p, &v, sizeof(v)); }

// out[j0 : j0 + kVectors kLanes] = x [K] W[:, j0 : ...] for W [K, N] row-major, each sum over k
// split into kPhases partial sums (k = phase mod kPhases), added in phase order at the end.
template <int kVectors, int kPhases>
static void VectorTimesTile(int64_t K, int64_t N, const float* __restrict x,
                            const float* __restrict w, int64_t j0, float* __restrict out) {
  Vec acc[kPhases][kVectors] = {};
  int64_t k = 0;
  for (; k + kPhases <= K; k += kPhases) {
#pragma GCC unroll 8
    for (int phase = 0; phase < kPhases; ++phase) {
      const float* row = w + (k + phase) * N + j0;
      const float xk = x[k + phase];
#pragma GCC unroll 8
      for (int v = 0; v < kVectors; ++v) acc[phase][v] += xk * Load(row + v * kLanes);
    }
  }
  for (; k < K; ++k) {
    const float xk = x[k];
#pragma GCC unroll 8
    for (int v = 0; v < kVectors; ++v) acc[0][v] += xk * Load(w + k * N + j0 + v * kLanes);
  }
#pragma GCC unroll 8
  for (int v = 0; v < kVectors; ++v) {
    Vec sum = acc[0][v];
#pragma GCC unroll 8
    for (int phase = 1; phase < kPhases; ++phase) sum += acc[phase][v];
    Store(out + j0 + v * kLanes, sum);
  }
}

// Columns [j0, j0 + columns) of x W, their sums split kPhases ways; `columns` a multiple of 16.
template <int kPhases>
static void VectorTimesColumns(int64_t K, int64_t N, const float* __restrict x,
                               const float* __restrict w, int64_t j0, int64_t columns,
                               float* __restrict out) {
  constexpr int kVectors = kAccumulators / kPhases;
  for (int64_t j = j0; j < j0 + columns; j += kVectors * kLanes) {
    VectorTimesTile<kVectors, kPhases>(K, N, x, w, j, out);
  }
}

// out [N] = x [K] W [K, N], W row-major: blocks of 128 columns summed in one chain per column,
// then a block of 64 in two, then blocks of 16 in eight (fewer columns, more chains), then the
// last N mod 16 columns one by one.
static void VectorTimesMatrix(int64_t K, int64_t N, const float* __restrict x,
                              const float* __restrict w, float* __restrict out) {
  int64_t j = 0;
  for (; j + 128 <= N; j += 128) VectorTimesColumns<1>(K, N, x, w, j, 128, out);
  for (; j + 64 <= N; j += 64) VectorTimesColumns<2>(K, N, x, w, j, 64, out);
  for (; j + 16 <= N; j += 16) VectorTimesColumns<8>(K, N, x, w, j, 16, out);
  for (; j < N; ++j) {
    float sum = 0.0f;
    for (int64_t k = 0; k < K; ++k) sum += x[k] * w[k * N + j];
    out[j] = sum;
  }
}

// out [K] = W [K, N] x [N], W row-major. Where N is a multiple of 16, each dot product runs as
// 16 partial sums (j mod 16), added in lane order at the end, for 8 rows at a time (the last K
// mod 8 rows, and every row otherwise, one plain sum each).
constexpr int64_t kDotLanes = 16, kRows = 8;
static void MatrixTimesVector(int64_t K, int64_t N, const float* __restrict w,
                              const float* __restrict x, float* __restrict out) {
  constexpr int kSplit = kDotLanes / kLanes;                 // vectors per partial-sum set
  constexpr int kRowsAtOnce = kAccumulators / kSplit;        // rows per tile
  static_assert(kRows % kRowsAtOnce == 0, "a tile of rows never crosses a group of kRows");
  int64_t k = 0;
  for (; k + kRows <= K && N % kDotLanes == 0; k += kRows) {
    for (int64_t k0 = k; k0 < k + kRows; k0 += kRowsAtOnce) {
      Vec acc[kRowsAtOnce][kSplit] = {};
      for (int64_t j = 0; j < N; j += kDotLanes) {
        Vec xj[kSplit];
#pragma GCC unroll 4
        for (int s = 0; s < kSplit; ++s) xj[s] = Load(x + j + s * kLanes);
#pragma GCC unroll 8
        for (int r = 0; r < kRowsAtOnce; ++r) {
#pragma GCC unroll 4
          for (int s = 0; s < kSplit; ++s) acc[r][s] += Load(w + (k0 + r) * N + j + s * kLanes) * xj[s];
        }
      }
#pragma GCC unroll 8
      for (int r = 0; r < kRowsAtOnce; ++r) {
        float sum = 0.0f;
        for (int s = 0; s < kSplit; ++s) {
          for (int64_t lane = 0; lane < kLanes; ++lane) sum += acc[r][s][lane];
        }
        out[k0 + r] = sum;
      }
    }
  }
  for (; k < K; ++k) {
    float sum = 0.0f;
    for (int64_t j = 0; j < N; ++j) sum += w[k * N + j] * x[j];
    out[k] = sum;
  }
}

// d_kernel[k0 : k0 + kRowsAtOnce, j0 : j0 + kVectors kLanes] = h_prev^T dz over R steps, one
// chain per element over r; each load of dz is shared by kRowsAtOnce rows.
template <int kRowsAtOnce, int kVectors>
static void WeightGradientTile(int64_t R, int64_t H, int64_t G, const float* __restrict h_prev,
                               const float* __restrict dz, int64_t k0, int64_t j0,
                               float* __restrict d_kernel) {
  Vec acc[kRowsAtOnce][kVectors] = {};
  for (int64_t r = 0; r < R; ++r) {
    Vec d[kVectors];
#pragma GCC unroll 4
    for (int v = 0; v < kVectors; ++v) d[v] = Load(dz + r * G + j0 + v * kLanes);
#pragma GCC unroll 4
    for (int q = 0; q < kRowsAtOnce; ++q) {
      const float h = h_prev[r * H + k0 + q];
#pragma GCC unroll 4
      for (int v = 0; v < kVectors; ++v) acc[q][v] += h * d[v];
    }
  }
#pragma GCC unroll 4
  for (int q = 0; q < kRowsAtOnce; ++q) {
#pragma GCC unroll 4
    for (int v = 0; v < kVectors; ++v) Store(d_kernel + (k0 + q) * G + j0 + v * kLanes, acc[q][v]);
  }
}

// The recurrent kernel's and the bias's gradients over all R = T * B steps:
// d_kernel [H, G] = h_prev^T [H, R] dz [R, G] and d_bias [G] = sum over R of dz; columns in
// blocks of 64 (the last G mod 64 one by one), rows kGradientRows at a time (AVX-512's 32
// registers hold 4 rows of 64 columns, AVX's 16 hold 2 rows of 32).
constexpr int kGradientRows = kLanes == 16 ? 4 : 2;
constexpr int kGradientVectors = 4;
static void WeightGradients(int64_t R, int64_t H, int64_t G, const float* __restrict h_prev,
                            const float* __restrict dz, float* __restrict d_kernel,
                            float* __restrict d_bias) {
  constexpr int64_t kTileColumns = kGradientVectors * kLanes;
  int64_t j = 0;
  for (; j + 64 <= G; j += 64) {
    for (int64_t j0 = j; j0 < j + 64; j0 += kTileColumns) {
      int64_t k = 0;
      for (; k + kGradientRows <= H; k += kGradientRows) {
        WeightGradientTile<kGradientRows, kGradientVectors>(R, H, G, h_prev, dz, k, j0, d_kernel);
      }
      for (; k < H; ++k) WeightGradientTile<1, kGradientVectors>(R, H, G, h_prev, dz, k, j0, d_kernel);
    }
  }
  for (; j < G; ++j) {
    for (int64_t k = 0; k < H; ++k) {
      float sum = 0.0f;
      for (int64_t r = 0; r < R; ++r) sum += h_prev[r * H + k] * dz[r * G + j];
      d_kernel[k * G + j] = sum;
    }
  }
  std::memset(d_bias, 0, G * sizeof(float));
  for (int64_t r = 0; r < R; ++r) {
#pragma omp simd
    for (int64_t jj = 0; jj < G; ++jj) d_bias[jj] += dz[r * G + jj];
  }
}

// One sequence's forward loop; shapes as at the top of this file, without leading dimensions.
static void ForwardSequence(int64_t T, int64_t B, int64_t H, const float* z_input, const float* w,
                            const bool* starts, float* c, float* h, float* hs, float* const residuals[kResiduals]) {
  const int64_t G = 4 * H;
  std::vector<float> z(G);
  for (int64_t t = 0; t < T; ++t) {
    for (int64_t b = 0; b < B; ++b) {
      float* cb = c + b * H;
      float* hb = h + b * H;
      if (starts[t * B + b]) {
        std::memset(cb, 0, H * sizeof(float));
        std::memset(hb, 0, H * sizeof(float));
      }
      VectorTimesMatrix(H, G, hb, w, z.data());
      const int64_t at = (t * B + b) * H;
      GatesStep(H, z_input + (t * B + b) * G, z.data(), cb, hb, residuals[0] + at,
                residuals[1] + at, residuals[2] + at, residuals[3] + at, residuals[4] + at,
                residuals[5] + at, residuals[6] + at);
      std::memcpy(hs + at, hb, H * sizeof(float));
    }
  }
}

// One sequence's backward loop; (dc, dh) [B, H] hold the carry's cotangent after the last step
// on entry and before the first step on return. `w` is W_h [H, 4H].
static void BackwardSequence(int64_t T, int64_t B, int64_t H, const float* w, const bool* starts,
                             const float* dhs, const float* const residuals[kResiduals],
                             float* dc, float* dh, float* dz_all) {
  const int64_t G = 4 * H;
  const float *c_prev = residuals[0], *gate_i = residuals[2], *gate_f = residuals[3],
              *gate_g = residuals[4], *gate_o = residuals[5], *tanh_c = residuals[6];
  for (int64_t t = T - 1; t >= 0; --t) {
    for (int64_t b = 0; b < B; ++b) {
      const int64_t at = (t * B + b) * H;
      float* dcb = dc + b * H;
      float* dhb = dh + b * H;
      float* dz = dz_all + (t * B + b) * G;
      GatesGradient(H, c_prev + at, gate_i + at, gate_f + at, gate_g + at, gate_o + at,
                    tanh_c + at, dhs + at, dcb, dhb, dz);
      MatrixTimesVector(H, G, w, dz, dhb);  // dh_prev = W_h dz, i.e. dz W_h^T
      if (starts[t * B + b]) {
        std::memset(dcb, 0, H * sizeof(float));
        std::memset(dhb, 0, H * sizeof(float));
      }
    }
  }
}

// Problem p's `count` floats of `result`, first set to the same floats of `initial`: the
// carry (or its cotangent) that a loop then updates in place.
static float* CopiedSlice(const F32& initial, F32Out& result, int64_t p, int64_t count) {
  float* slice = result->typed_data() + p * count;
  std::memcpy(slice, initial.typed_data() + p * count, count * sizeof(float));
  return slice;
}

// Leading dimensions (seeds under vmap) are independent problems; returns how many.
static int64_t Problems(ffi::Span<const int64_t> dims, int64_t own_rank) {
  int64_t problems = 1;
  for (int64_t d = 0; d + own_rank < static_cast<int64_t>(dims.size()); ++d) problems *= dims[d];
  return problems;
}

ffi::Error Forward(F32 z_input, F32 hidden_kernel, F32 c0, F32 h0, Pred starts,
                   F32Out c_last, F32Out h_last, F32Out hs, F32Out c_prev,
                   F32Out h_prev, F32Out gate_i, F32Out gate_f, F32Out gate_g,
                   F32Out gate_o, F32Out tanh_c) {
  auto dims = z_input.dimensions();  // [..., T, B, 4H]
  const int64_t rank = dims.size();
  const int64_t T = dims[rank - 3], B = dims[rank - 2], H = hidden_kernel.dimensions().back() / 4;
  if (dims[rank - 1] != 4 * H || hidden_kernel.dimensions()[hidden_kernel.dimensions().size() - 2] != H) {
    return ffi::Error::InvalidArgument("lstm forward: expected z_input [..., T, B, 4H] and hidden_kernel [..., H, 4H]");
  }
  F32Out* residual_buffers[kResiduals] = {&c_prev, &h_prev, &gate_i, &gate_f, &gate_g, &gate_o, &tanh_c};
  for (int64_t p = 0, problems = Problems(dims, 3); p < problems; ++p) {
    float* c = CopiedSlice(c0, c_last, p, B * H);
    float* h = CopiedSlice(h0, h_last, p, B * H);
    float* residuals[kResiduals];
    for (int r = 0; r < kResiduals; ++r) residuals[r] = (*residual_buffers[r])->typed_data() + p * T * B * H;
    ForwardSequence(T, B, H, z_input.typed_data() + p * T * B * 4 * H,
                    hidden_kernel.typed_data() + p * H * 4 * H, starts.typed_data() + p * T * B, c,
                    h, hs->typed_data() + p * T * B * H, residuals);
  }
  return ffi::Error::Success();
}

ffi::Error Backward(F32 hidden_kernel, Pred starts, F32 dhs, F32 dc_last, F32 dh_last,
                    F32 c_prev, F32 h_prev, F32 gate_i, F32 gate_f, F32 gate_g, F32 gate_o,
                    F32 tanh_c, F32Out dc_first, F32Out dh_first, F32Out dz,
                    F32Out d_hidden_kernel, F32Out d_bias) {
  auto dims = dhs.dimensions();  // [..., T, B, H]
  const int64_t rank = dims.size();
  const int64_t T = dims[rank - 3], B = dims[rank - 2], H = dims[rank - 1], G = 4 * H;
  if (hidden_kernel.dimensions().back() != G) {
    return ffi::Error::InvalidArgument("lstm backward: expected hidden_kernel [..., H, 4H]");
  }
  const F32* residual_buffers[kResiduals] = {&c_prev, &h_prev, &gate_i, &gate_f, &gate_g, &gate_o, &tanh_c};
  for (int64_t p = 0, problems = Problems(dims, 3); p < problems; ++p) {
    float* dc = CopiedSlice(dc_last, dc_first, p, B * H);
    float* dh = CopiedSlice(dh_last, dh_first, p, B * H);
    const float* residuals[kResiduals];
    for (int r = 0; r < kResiduals; ++r) residuals[r] = residual_buffers[r]->typed_data() + p * T * B * H;
    float* dz_p = dz->typed_data() + p * T * B * G;
    BackwardSequence(T, B, H, hidden_kernel.typed_data() + p * H * G, starts.typed_data() + p * T * B,
                     dhs.typed_data() + p * T * B * H, residuals, dc, dh, dz_p);
    WeightGradients(T * B, H, G, residuals[1], dz_p, d_hidden_kernel->typed_data() + p * H * G,
                    d_bias->typed_data() + p * G);
  }
  return ffi::Error::Success();
}

}  // namespace

XLA_FFI_DEFINE_HANDLER_SYMBOL(PiJaxLstmForward, Forward,
                              ffi::Ffi::Bind()
                                  .Arg<F32>()   // z_input
                                  .Arg<F32>()   // hidden_kernel
                                  .Arg<F32>()   // c0
                                  .Arg<F32>()   // h0
                                  .Arg<Pred>()  // starts
                                  .Ret<F32>()   // c_last
                                  .Ret<F32>()   // h_last
                                  .Ret<F32>()   // hs
                                  .Ret<F32>()   // c_prev
                                  .Ret<F32>()   // h_prev
                                  .Ret<F32>()   // i
                                  .Ret<F32>()   // f
                                  .Ret<F32>()   // g
                                  .Ret<F32>()   // o
                                  .Ret<F32>()); // tanh_c

XLA_FFI_DEFINE_HANDLER_SYMBOL(PiJaxLstmBackward, Backward,
                              ffi::Ffi::Bind()
                                  .Arg<F32>()   // hidden_kernel
                                  .Arg<Pred>()  // starts
                                  .Arg<F32>()   // dhs
                                  .Arg<F32>()   // dc_last
                                  .Arg<F32>()   // dh_last
                                  .Arg<F32>()   // c_prev
                                  .Arg<F32>()   // h_prev
                                  .Arg<F32>()   // i
                                  .Arg<F32>()   // f
                                  .Arg<F32>()   // g
                                  .Arg<F32>()   // o
                                  .Arg<F32>()   // tanh_c
                                  .Ret<F32>()   // dc_first
                                  .Ret<F32>()   // dh_first
                                  .Ret<F32>()   // dz
                                  .Ret<F32>()   // d_hidden_kernel
                                  .Ret<F32>()); // d_bias

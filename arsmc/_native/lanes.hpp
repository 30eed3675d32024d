// Scalar types that run Pinocchio's algorithms on several runs at once.
//
// Pinocchio's algorithms are templates on the scalar type. With `Lanes<N>` (N doubles
// in GCC's vector extension) one ABA call advances N runs of a batch, each lane doing
// exactly the arithmetic of a run alone; `Lanes1` (one double) is the same code for a
// run alone. Eigen treats both as custom scalars, so it evaluates every expression in
// the same order for both, and with FMA contraction off (setup.py) lane l of a
// `Lanes<N>` call gives the bits of the `Lanes1` call on run l. A
// run therefore gives the same numbers alone or in a batch of any size; against
// Pinocchio's own `double` build (whose Eigen kernels sum some products in another
// order) they agree to round-off.
//
// Only the joint types of `ArmJoints` are instantiated: revolute and prismatic about an
// axis. Pinocchio's branches on values live in other joint types; the comparisons below
// exist for code that is compiled but never run (the mimic joint Pinocchio's data
// structures require), and stop the process if lanes ever disagree.
#pragma once

#include <cmath>
#include <limits>

#include <Eigen/Core>

namespace arsmc {

// N runs' values of one scalar (N = 4 or 8), in GCC's vector extension: SSE2 or AVX
// instructions do the N lanes' arithmetic, each lane's in IEEE double as a run alone's.
// GCC's vector types take a constant size: one per width.
template <int N> struct RawLanes;
template <> struct RawLanes<4> { typedef double type __attribute__((vector_size(32))); };
template <> struct RawLanes<8> { typedef double type __attribute__((vector_size(64))); };

template <int N>
struct Lanes {
  typedef typename RawLanes<N>::type Raw;
  Raw x;
  Lanes() : x(Raw{} + 0.0) {}
  Lanes(double a) : x(Raw{} + a) {}  // NOLINT: Pinocchio converts constants implicitly
  Lanes(int a) : Lanes(static_cast<double>(a)) {}
  Lanes(long a) : Lanes(static_cast<double>(a)) {}
  Lanes(unsigned long a) : Lanes(static_cast<double>(a)) {}
  explicit Lanes(Raw r) : x(r) {}
  Lanes& operator+=(const Lanes& o) { x += o.x; return *this; }
  Lanes& operator-=(const Lanes& o) { x -= o.x; return *this; }
  Lanes& operator*=(const Lanes& o) { x *= o.x; return *this; }
  Lanes& operator/=(const Lanes& o) { x /= o.x; return *this; }
  // Friends, not templates: `2 * s` converts 2 as Pinocchio's expressions expect.
  friend Lanes operator+(const Lanes& a, const Lanes& b) { return Lanes(a.x + b.x); }
  friend Lanes operator-(const Lanes& a, const Lanes& b) { return Lanes(a.x - b.x); }
  friend Lanes operator*(const Lanes& a, const Lanes& b) { return Lanes(a.x * b.x); }
  friend Lanes operator/(const Lanes& a, const Lanes& b) { return Lanes(a.x / b.x); }
  friend Lanes operator-(const Lanes& a) { return Lanes(-a.x); }
  friend Lanes operator+(const Lanes& a) { return a; }
  // A comparison's answer where every lane gives the same one.
  friend bool operator==(const Lanes& a, const Lanes& b) { return uniform(a.x == b.x); }
  friend bool operator!=(const Lanes& a, const Lanes& b) { return !(a == b); }
  friend bool operator<(const Lanes& a, const Lanes& b) { return uniform(a.x < b.x); }
  friend bool operator>(const Lanes& a, const Lanes& b) { return uniform(a.x > b.x); }
  friend bool operator<=(const Lanes& a, const Lanes& b) { return uniform(a.x <= b.x); }
  friend bool operator>=(const Lanes& a, const Lanes& b) { return uniform(a.x >= b.x); }

 private:
  template <typename Mask>
  static bool uniform(const Mask& mask) {
    const bool first = mask[0] != 0;
    for (int i = 1; i < N; ++i) {
      if ((mask[i] != 0) != first) __builtin_trap();
    }
    return first;
  }
};

#define ARSMC_LANEWISE1(name)                                       \
  template <int N>                                                  \
  inline Lanes<N> name(const Lanes<N>& a) {                         \
    Lanes<N> r;                                                     \
    for (int i = 0; i < N; ++i) r.x[i] = std::name(a.x[i]);         \
    return r;                                                       \
  }
#define ARSMC_LANEWISE2(name)                                       \
  template <int N>                                                  \
  inline Lanes<N> name(const Lanes<N>& a, const Lanes<N>& b) {      \
    Lanes<N> r;                                                     \
    for (int i = 0; i < N; ++i) r.x[i] = std::name(a.x[i], b.x[i]); \
    return r;                                                       \
  }
ARSMC_LANEWISE1(sin)
ARSMC_LANEWISE1(cos)
ARSMC_LANEWISE1(sqrt)
ARSMC_LANEWISE1(abs)
ARSMC_LANEWISE1(fabs)
ARSMC_LANEWISE2(max)
ARSMC_LANEWISE2(min)
ARSMC_LANEWISE2(atan2)

// One run's value: the same code path as a lane of Lanes<N>.
struct Lanes1 {
  double x;
  Lanes1() : x(0.0) {}
  Lanes1(double a) : x(a) {}  // NOLINT: as Lanes<N>
  Lanes1(int a) : x(a) {}
  Lanes1(long a) : x(static_cast<double>(a)) {}
  Lanes1(unsigned long a) : x(static_cast<double>(a)) {}
  Lanes1& operator+=(const Lanes1& o) { x += o.x; return *this; }
  Lanes1& operator-=(const Lanes1& o) { x -= o.x; return *this; }
  Lanes1& operator*=(const Lanes1& o) { x *= o.x; return *this; }
  Lanes1& operator/=(const Lanes1& o) { x /= o.x; return *this; }
};

inline Lanes1 operator+(const Lanes1& a, const Lanes1& b) { return Lanes1(a.x + b.x); }
inline Lanes1 operator-(const Lanes1& a, const Lanes1& b) { return Lanes1(a.x - b.x); }
inline Lanes1 operator*(const Lanes1& a, const Lanes1& b) { return Lanes1(a.x * b.x); }
inline Lanes1 operator/(const Lanes1& a, const Lanes1& b) { return Lanes1(a.x / b.x); }
inline Lanes1 operator-(const Lanes1& a) { return Lanes1(-a.x); }
inline Lanes1 operator+(const Lanes1& a) { return a; }
inline bool operator==(const Lanes1& a, const Lanes1& b) { return a.x == b.x; }
inline bool operator!=(const Lanes1& a, const Lanes1& b) { return a.x != b.x; }
inline bool operator<(const Lanes1& a, const Lanes1& b) { return a.x < b.x; }
inline bool operator>(const Lanes1& a, const Lanes1& b) { return a.x > b.x; }
inline bool operator<=(const Lanes1& a, const Lanes1& b) { return a.x <= b.x; }
inline bool operator>=(const Lanes1& a, const Lanes1& b) { return a.x >= b.x; }
inline Lanes1 sin(const Lanes1& a) { return Lanes1(std::sin(a.x)); }
inline Lanes1 cos(const Lanes1& a) { return Lanes1(std::cos(a.x)); }
inline Lanes1 sqrt(const Lanes1& a) { return Lanes1(std::sqrt(a.x)); }
inline Lanes1 abs(const Lanes1& a) { return Lanes1(std::abs(a.x)); }
inline Lanes1 fabs(const Lanes1& a) { return Lanes1(std::fabs(a.x)); }
inline Lanes1 max(const Lanes1& a, const Lanes1& b) { return Lanes1(std::max(a.x, b.x)); }
inline Lanes1 min(const Lanes1& a, const Lanes1& b) { return Lanes1(std::min(a.x, b.x)); }
inline Lanes1 atan2(const Lanes1& a, const Lanes1& b) { return Lanes1(std::atan2(a.x, b.x)); }

// Lane access shared by both types.
template <int N> inline double& lane(Lanes<N>& s, int l) { return s.x[l]; }
template <int N> inline double lane(const Lanes<N>& s, int l) { return s.x[l]; }
inline double& lane(Lanes1& s, int) { return s.x; }
inline double lane(const Lanes1& s, int) { return s.x; }
template <typename S> struct Width;
template <int N> struct Width<Lanes<N>> { static constexpr int value = N; };
template <> struct Width<Lanes1> { static constexpr int value = 1; };

}  // namespace arsmc

namespace Eigen {

template <typename S>
struct LanesTraits : GenericNumTraits<double> {
  typedef S Real;
  typedef S NonInteger;
  typedef S Nested;
  typedef S Literal;
  enum {
    IsComplex = 0,
    IsInteger = 0,
    IsSigned = 1,
    RequireInitialization = 1,
    ReadCost = 1,
    AddCost = 1,
    MulCost = 1
  };
  static inline S epsilon() { return S(std::numeric_limits<double>::epsilon()); }
  static inline S dummy_precision() { return S(1e-12); }
  static inline S highest() { return S(std::numeric_limits<double>::max()); }
  static inline S lowest() { return S(std::numeric_limits<double>::lowest()); }
  static inline int digits10() { return std::numeric_limits<double>::digits10; }
};
template <int N> struct NumTraits<arsmc::Lanes<N>> : LanesTraits<arsmc::Lanes<N>> {};
template <> struct NumTraits<arsmc::Lanes1> : LanesTraits<arsmc::Lanes1> {};

}  // namespace Eigen

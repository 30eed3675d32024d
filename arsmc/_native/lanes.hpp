// Scalar types that run Pinocchio's algorithms on several runs at once.
//
// Pinocchio's algorithms are templates on the scalar type. With `Lanes4` (four doubles
// in one vector register pair, GCC's vector extension) one ABA call advances four runs
// of a batch, each lane doing exactly the arithmetic of a run alone; `Lanes1` (one
// double) is the same code for a run alone. Eigen treats both as custom scalars, so it
// evaluates every expression in the same order for both, and with FMA contraction off
// (setup.py) lane l of a `Lanes4` call gives the bits of the `Lanes1` call on run l. A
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

typedef double Raw4 __attribute__((vector_size(32)));

// Four runs' values of one scalar.
struct Lanes4 {
  Raw4 x;
  Lanes4() : x{0.0, 0.0, 0.0, 0.0} {}
  Lanes4(double a) : x{a, a, a, a} {}  // NOLINT: Pinocchio converts constants implicitly
  Lanes4(int a) : Lanes4(static_cast<double>(a)) {}
  Lanes4(long a) : Lanes4(static_cast<double>(a)) {}
  Lanes4(unsigned long a) : Lanes4(static_cast<double>(a)) {}
  explicit Lanes4(Raw4 r) : x(r) {}
  Lanes4& operator+=(const Lanes4& o) { x += o.x; return *this; }
  Lanes4& operator-=(const Lanes4& o) { x -= o.x; return *this; }
  Lanes4& operator*=(const Lanes4& o) { x *= o.x; return *this; }
  Lanes4& operator/=(const Lanes4& o) { x /= o.x; return *this; }
};

inline Lanes4 operator+(const Lanes4& a, const Lanes4& b) { return Lanes4(a.x + b.x); }
inline Lanes4 operator-(const Lanes4& a, const Lanes4& b) { return Lanes4(a.x - b.x); }
inline Lanes4 operator*(const Lanes4& a, const Lanes4& b) { return Lanes4(a.x * b.x); }
inline Lanes4 operator/(const Lanes4& a, const Lanes4& b) { return Lanes4(a.x / b.x); }
inline Lanes4 operator-(const Lanes4& a) { return Lanes4(-a.x); }
inline Lanes4 operator+(const Lanes4& a) { return a; }

// A comparison's answer where every lane gives the same one.
inline bool uniform(Raw4 mask) {
  const bool first = mask[0] != 0;
  for (int i = 1; i < 4; ++i) {
    if ((mask[i] != 0) != first) __builtin_trap();
  }
  return first;
}
inline bool operator==(const Lanes4& a, const Lanes4& b) { return uniform(a.x == b.x); }
inline bool operator!=(const Lanes4& a, const Lanes4& b) { return !(a == b); }
inline bool operator<(const Lanes4& a, const Lanes4& b) { return uniform(a.x < b.x); }
inline bool operator>(const Lanes4& a, const Lanes4& b) { return uniform(a.x > b.x); }
inline bool operator<=(const Lanes4& a, const Lanes4& b) { return uniform(a.x <= b.x); }
inline bool operator>=(const Lanes4& a, const Lanes4& b) { return uniform(a.x >= b.x); }

#define ARSMC_LANEWISE1(name)                                      \
  inline Lanes4 name(const Lanes4& a) {                            \
    Lanes4 r;                                                      \
    for (int i = 0; i < 4; ++i) r.x[i] = std::name(a.x[i]);        \
    return r;                                                      \
  }
#define ARSMC_LANEWISE2(name)                                      \
  inline Lanes4 name(const Lanes4& a, const Lanes4& b) {           \
    Lanes4 r;                                                      \
    for (int i = 0; i < 4; ++i) r.x[i] = std::name(a.x[i], b.x[i]); \
    return r;                                                      \
  }
ARSMC_LANEWISE1(sin)
ARSMC_LANEWISE1(cos)
ARSMC_LANEWISE1(sqrt)
ARSMC_LANEWISE1(abs)
ARSMC_LANEWISE1(fabs)
ARSMC_LANEWISE2(max)
ARSMC_LANEWISE2(min)
ARSMC_LANEWISE2(atan2)

// One run's value: the same code path as a lane of Lanes4.
struct Lanes1 {
  double x;
  Lanes1() : x(0.0) {}
  Lanes1(double a) : x(a) {}  // NOLINT: as Lanes4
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
inline double& lane(Lanes4& s, int l) { return s.x[l]; }
inline double lane(const Lanes4& s, int l) { return s.x[l]; }
inline double& lane(Lanes1& s, int) { return s.x; }
inline double lane(const Lanes1& s, int) { return s.x; }
template <typename S> struct Width;
template <> struct Width<Lanes4> { static constexpr int value = 4; };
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
template <> struct NumTraits<arsmc::Lanes4> : LanesTraits<arsmc::Lanes4> {};
template <> struct NumTraits<arsmc::Lanes1> : LanesTraits<arsmc::Lanes1> {};

}  // namespace Eigen

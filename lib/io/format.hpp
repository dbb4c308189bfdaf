#pragma once
// Numbers in messages: 6 significant digits, never the 300 digits of a huge value printed
// in fixed notation.
#include <cstdio>
#include <string>

namespace percola::io {

inline std::string number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// 17 significant digits: reading the text back gives the same double (files for other
// programs: XDMF, LAMMPS dumps, VTK).
inline std::string exact(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

}  // namespace percola::io

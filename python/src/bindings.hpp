// The parts of the `imulab` Python module (pybind11): each binds one host library's entry points, and
// the conversions between a recording and the dict of numpy arrays that Python sees.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "imulab/core/imu_sample.hpp"
#include "imulab/core/types.hpp"
#include "imulab/io/recording.hpp"

namespace imulab::python {

namespace py = pybind11;

// C-contiguous float64, converted (copied) from any other dtype or layout.
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

void bind_estimators(py::module_& m);
void bind_recordings(py::module_& m);
void bind_analysis(py::module_& m);

// A recording as Python sees it (read()'s documented dict): t (s), gyr (rad/s, N×3), acc (m/s², N×3),
// the optional columns, rate_hz (Hz or None), meta (str → str), source.
py::dict to_dict(const host::Recording& rec);
// The reverse, for write() and the analyses; `what` names the caller in messages. Throws
// std::invalid_argument naming a missing key or an array of the wrong shape.
host::Recording from_dict(const py::dict& data, const char* what);

// The N×`cols` array under `name` (cols 0: one dimension), checked; `what` names the caller.
Array column(const py::handle& value, const char* name, std::size_t cols, const char* what);
// The rows of gyr, acc (and t when given), checked to agree; and rows first … first + out.size() of
// them as samples (t = i / rate_hz without t), for a caller that goes through them in pieces.
std::size_t rows_of(const Array& gyr, const Array& acc, const Array* t, const char* what,
                    const Array* mag = nullptr);
// Samples first… of the arrays into `out`; `mag` (µT, N×3; a row of NaN: no reading) may be None.
void fill_samples(const Array& gyr, const Array& acc, const Array* t, double rate_hz, std::size_t first,
                  std::span<ImuSampled> out, const Array* mag = nullptr);
// N×3 arrays as samples; `t` (s) may be None: then t = i / rate_hz.
std::vector<ImuSampled> samples_of(const Array& gyr, const Array& acc, const Array* t, double rate_hz,
                                   const char* what, const Array* mag = nullptr);
// N×4 [w x y z] array of quaternions, and back.
py::array_t<double> quat_array(const std::vector<Quatd>& q);
std::vector<Quatd> quats_of(const Array& q, const char* name, const char* what);

}  // namespace imulab::python

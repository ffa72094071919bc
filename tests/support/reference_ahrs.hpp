// The authors' reference codes of the Madgwick and Mahony filters (x-io's MadgwickAHRS.c and
// MahonyAHRS.c, IMU update), transcribed literally in double with 1/sqrt for the fast inverse square
// root: the oracles the estimator tests compare with, and in bench/ the cost of the published code
// on the same samples beside imulab's.
#pragma once

#include <cmath>

namespace imulab::test {

// MadgwickAHRS.c, MadgwickAHRSupdateIMU (S. Madgwick, 2011), with sampleFreq = 1/dt.
struct MadgwickC {
  double beta, q0 = 1, q1 = 0, q2 = 0, q3 = 0;
  void update(double gx, double gy, double gz, double ax, double ay, double az, double dt) {
    double qDot1 = 0.5 * (-q1 * gx - q2 * gy - q3 * gz);
    double qDot2 = 0.5 * (q0 * gx + q2 * gz - q3 * gy);
    double qDot3 = 0.5 * (q0 * gy - q1 * gz + q3 * gx);
    double qDot4 = 0.5 * (q0 * gz + q1 * gy - q2 * gx);
    if (!((ax == 0.0) && (ay == 0.0) && (az == 0.0))) {
      double recipNorm = 1.0 / std::sqrt(ax * ax + ay * ay + az * az);
      ax *= recipNorm, ay *= recipNorm, az *= recipNorm;
      double _2q0 = 2.0 * q0, _2q1 = 2.0 * q1, _2q2 = 2.0 * q2, _2q3 = 2.0 * q3, _4q0 = 4.0 * q0,
             _4q1 = 4.0 * q1, _4q2 = 4.0 * q2, _8q1 = 8.0 * q1, _8q2 = 8.0 * q2, q0q0 = q0 * q0,
             q1q1 = q1 * q1, q2q2 = q2 * q2, q3q3 = q3 * q3;
      double s0 = _4q0 * q2q2 + _2q2 * ax + _4q0 * q1q1 - _2q1 * ay;
      double s1 = _4q1 * q3q3 - _2q3 * ax + 4.0 * q0q0 * q1 - _2q0 * ay - _4q1 + _8q1 * q1q1 + _8q1 * q2q2 +
                  _4q1 * az;
      double s2 = 4.0 * q0q0 * q2 + _2q0 * ax + _4q2 * q3q3 - _2q3 * ay - _4q2 + _8q2 * q1q1 + _8q2 * q2q2 +
                  _4q2 * az;
      double s3 = 4.0 * q1q1 * q3 - _2q1 * ax + 4.0 * q2q2 * q3 - _2q2 * ay;
      recipNorm = 1.0 / std::sqrt(s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3);
      s0 *= recipNorm, s1 *= recipNorm, s2 *= recipNorm, s3 *= recipNorm;
      qDot1 -= beta * s0, qDot2 -= beta * s1, qDot3 -= beta * s2, qDot4 -= beta * s3;
    }
    q0 += qDot1 * dt, q1 += qDot2 * dt, q2 += qDot3 * dt, q3 += qDot4 * dt;
    const double recipNorm = 1.0 / std::sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3);
    q0 *= recipNorm, q1 *= recipNorm, q2 *= recipNorm, q3 *= recipNorm;
  }
};

// MahonyAHRS.c, MahonyAHRSupdateIMU (S. Madgwick, 2011): twoKp = 2·Kp, twoKi = 2·Ki.
struct MahonyC {
  double twoKp, twoKi, q0 = 1, q1 = 0, q2 = 0, q3 = 0, ifbx = 0, ifby = 0, ifbz = 0;
  void update(double gx, double gy, double gz, double ax, double ay, double az, double dt) {
    if (!((ax == 0.0) && (ay == 0.0) && (az == 0.0))) {
      const double recipNorm = 1.0 / std::sqrt(ax * ax + ay * ay + az * az);
      ax *= recipNorm, ay *= recipNorm, az *= recipNorm;
      const double halfvx = q1 * q3 - q0 * q2, halfvy = q0 * q1 + q2 * q3, halfvz = q0 * q0 - 0.5 + q3 * q3;
      const double halfex = (ay * halfvz - az * halfvy), halfey = (az * halfvx - ax * halfvz),
                   halfez = (ax * halfvy - ay * halfvx);
      if (twoKi > 0.0) {
        ifbx += twoKi * halfex * dt, ifby += twoKi * halfey * dt, ifbz += twoKi * halfez * dt;
        gx += ifbx, gy += ifby, gz += ifbz;
      } else {
        ifbx = ifby = ifbz = 0.0;
      }
      gx += twoKp * halfex, gy += twoKp * halfey, gz += twoKp * halfez;
    }
    gx *= (0.5 * dt), gy *= (0.5 * dt), gz *= (0.5 * dt);
    const double qa = q0, qb = q1, qc = q2;
    q0 += (-qb * gx - qc * gy - q3 * gz);
    q1 += (qa * gx + qc * gz - q3 * gy);
    q2 += (qa * gy - qb * gz + q3 * gx);
    q3 += (qa * gz + qb * gy - qc * gx);
    const double recipNorm = 1.0 / std::sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3);
    q0 *= recipNorm, q1 *= recipNorm, q2 *= recipNorm, q3 *= recipNorm;
  }
};

}  // namespace imulab::test

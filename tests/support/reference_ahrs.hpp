// The authors' reference codes of the Madgwick and Mahony filters (x-io's MadgwickAHRS.c and
// MahonyAHRS.c, IMU and MARG updates), transcribed literally in double with 1/sqrt for the fast inverse
// square root: the oracles the estimator tests compare with, and in bench/ the cost of the published code on
// the same samples beside imulab's.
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

// MadgwickAHRS.c, MadgwickAHRSupdate (MARG, S. Madgwick, 2011): its earth frame has x north, z up
// (b = (b_x, 0, b_z), report eq. 46). `fixed`: 2·b_x and 2·b_z as the report's eq. 46 has them; the
// published code computes `_2bx = sqrt(hx² + hy²)` and `_2bz = hz`, a factor 2 short (BROAD issue #1).
struct MadgwickMargC {
  double beta;
  bool fixed = true;
  double q0 = 1, q1 = 0, q2 = 0, q3 = 0;
  void update(double gx, double gy, double gz, double ax, double ay, double az, double mx, double my,
              double mz, double dt) {
    double qDot1 = 0.5 * (-q1 * gx - q2 * gy - q3 * gz);
    double qDot2 = 0.5 * (q0 * gx + q2 * gz - q3 * gy);
    double qDot3 = 0.5 * (q0 * gy - q1 * gz + q3 * gx);
    double qDot4 = 0.5 * (q0 * gz + q1 * gy - q2 * gx);
    if (!((ax == 0.0) && (ay == 0.0) && (az == 0.0))) {
      double recipNorm = 1.0 / std::sqrt(ax * ax + ay * ay + az * az);
      ax *= recipNorm, ay *= recipNorm, az *= recipNorm;
      recipNorm = 1.0 / std::sqrt(mx * mx + my * my + mz * mz);
      mx *= recipNorm, my *= recipNorm, mz *= recipNorm;
      const double _2q0mx = 2.0 * q0 * mx, _2q0my = 2.0 * q0 * my, _2q0mz = 2.0 * q0 * mz,
                   _2q1mx = 2.0 * q1 * mx, _2q0 = 2.0 * q0, _2q1 = 2.0 * q1, _2q2 = 2.0 * q2, _2q3 = 2.0 * q3,
                   _2q0q2 = 2.0 * q0 * q2, _2q2q3 = 2.0 * q2 * q3, q0q0 = q0 * q0, q0q1 = q0 * q1,
                   q0q2 = q0 * q2, q0q3 = q0 * q3, q1q1 = q1 * q1, q1q2 = q1 * q2, q1q3 = q1 * q3,
                   q2q2 = q2 * q2, q2q3 = q2 * q3, q3q3 = q3 * q3;
      const double hx = mx * q0q0 - _2q0my * q3 + _2q0mz * q2 + mx * q1q1 + _2q1 * my * q2 + _2q1 * mz * q3 -
                        mx * q2q2 - mx * q3q3;
      const double hy = _2q0mx * q3 + my * q0q0 - _2q0mz * q1 + _2q1mx * q2 - my * q1q1 + my * q2q2 +
                        _2q2 * mz * q3 - my * q3q3;
      double _2bx = std::sqrt(hx * hx + hy * hy);
      double _2bz = -_2q0mx * q2 + _2q0my * q1 + mz * q0q0 + _2q1mx * q3 - mz * q1q1 + _2q2 * my * q3 -
                    mz * q2q2 + mz * q3q3;
      if (fixed) _2bx *= 2.0, _2bz *= 2.0;
      const double _4bx = 2.0 * _2bx, _4bz = 2.0 * _2bz;
      const double fx = 2.0 * q1q3 - _2q0q2 - ax, fy = 2.0 * q0q1 + _2q2q3 - ay,
                   fz = 1 - 2.0 * q1q1 - 2.0 * q2q2 - az;
      const double bx_ = _2bx * (0.5 - q2q2 - q3q3) + _2bz * (q1q3 - q0q2) - mx;
      const double by_ = _2bx * (q1q2 - q0q3) + _2bz * (q0q1 + q2q3) - my;
      const double bz_ = _2bx * (q0q2 + q1q3) + _2bz * (0.5 - q1q1 - q2q2) - mz;
      double s0 = -_2q2 * fx + _2q1 * fy - _2bz * q2 * bx_ + (-_2bx * q3 + _2bz * q1) * by_ + _2bx * q2 * bz_;
      double s1 = _2q3 * fx + _2q0 * fy - 4.0 * q1 * fz + _2bz * q3 * bx_ + (_2bx * q2 + _2bz * q0) * by_ +
                  (_2bx * q3 - _4bz * q1) * bz_;
      double s2 = -_2q0 * fx + _2q3 * fy - 4.0 * q2 * fz + (-_4bx * q2 - _2bz * q0) * bx_ +
                  (_2bx * q1 + _2bz * q3) * by_ + (_2bx * q0 - _4bz * q2) * bz_;
      double s3 = _2q1 * fx + _2q2 * fy + (-_4bx * q3 + _2bz * q1) * bx_ + (-_2bx * q0 + _2bz * q2) * by_ +
                  _2bx * q1 * bz_;
      recipNorm = 1.0 / std::sqrt(s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3);
      s0 *= recipNorm, s1 *= recipNorm, s2 *= recipNorm, s3 *= recipNorm;
      qDot1 -= beta * s0, qDot2 -= beta * s1, qDot3 -= beta * s2, qDot4 -= beta * s3;
    }
    q0 += qDot1 * dt, q1 += qDot2 * dt, q2 += qDot3 * dt, q3 += qDot4 * dt;
    const double recipNorm = 1.0 / std::sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3);
    q0 *= recipNorm, q1 *= recipNorm, q2 *= recipNorm, q3 *= recipNorm;
  }
};

// MahonyAHRS.c, MahonyAHRSupdate (MARG, S. Madgwick, 2011): x north, z up; twoKp = 2·Kp, twoKi = 2·Ki.
struct MahonyMargC {
  double twoKp, twoKi, q0 = 1, q1 = 0, q2 = 0, q3 = 0, ifbx = 0, ifby = 0, ifbz = 0;
  void update(double gx, double gy, double gz, double ax, double ay, double az, double mx, double my,
              double mz, double dt) {
    if (!((ax == 0.0) && (ay == 0.0) && (az == 0.0))) {
      double recipNorm = 1.0 / std::sqrt(ax * ax + ay * ay + az * az);
      ax *= recipNorm, ay *= recipNorm, az *= recipNorm;
      recipNorm = 1.0 / std::sqrt(mx * mx + my * my + mz * mz);
      mx *= recipNorm, my *= recipNorm, mz *= recipNorm;
      const double q0q0 = q0 * q0, q0q1 = q0 * q1, q0q2 = q0 * q2, q0q3 = q0 * q3, q1q1 = q1 * q1,
                   q1q2 = q1 * q2, q1q3 = q1 * q3, q2q2 = q2 * q2, q2q3 = q2 * q3, q3q3 = q3 * q3;
      const double hx = 2.0 * (mx * (0.5 - q2q2 - q3q3) + my * (q1q2 - q0q3) + mz * (q1q3 + q0q2));
      const double hy = 2.0 * (mx * (q1q2 + q0q3) + my * (0.5 - q1q1 - q3q3) + mz * (q2q3 - q0q1));
      const double bx = std::sqrt(hx * hx + hy * hy);
      const double bz = 2.0 * (mx * (q1q3 - q0q2) + my * (q2q3 + q0q1) + mz * (0.5 - q1q1 - q2q2));
      const double halfvx = q1q3 - q0q2, halfvy = q0q1 + q2q3, halfvz = q0q0 - 0.5 + q3q3;
      const double halfwx = bx * (0.5 - q2q2 - q3q3) + bz * (q1q3 - q0q2);
      const double halfwy = bx * (q1q2 - q0q3) + bz * (q0q1 + q2q3);
      const double halfwz = bx * (q0q2 + q1q3) + bz * (0.5 - q1q1 - q2q2);
      const double halfex = (ay * halfvz - az * halfvy) + (my * halfwz - mz * halfwy);
      const double halfey = (az * halfvx - ax * halfvz) + (mz * halfwx - mx * halfwz);
      const double halfez = (ax * halfvy - ay * halfvx) + (mx * halfwy - my * halfwx);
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

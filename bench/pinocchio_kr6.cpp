// kr6gen benchmark: Pinocchio baselines (fixed source).
//
// The model is built in code from bench/out/build/pin_model.h, which
// kr6gen/benchmarks/pin_model.py writes from the same model file as the
// kernels (joint placements from the chain factors, link inertias from the
// pseudo-inertias, payload added to the last link); the same numbers are also
// written as bench/out/kr6.urdf. Pinocchio is used header-only, so its
// algorithms are compiled here with exactly the flags of the C kernels.
//
// Each wrapper has the signature of the kr6gen f64 kernel it is compared with,
// and is called through the same benchmark loop. It copies its inputs into
// preallocated Eigen::VectorXd (Pinocchio's own vector type: handing it
// Eigen::Map views makes its API allocate temporaries on every call) and the
// result out of Pinocchio's Data, as a controller using Pinocchio would.
#if __has_include(<pinocchio/multibody.hpp>)
#include <pinocchio/multibody.hpp>  // Pinocchio 4
#else
#include <pinocchio/multibody/data.hpp>  // Pinocchio 3
#include <pinocchio/multibody/model.hpp>
#endif
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include "pin_model.h"

namespace {
pinocchio::Model *g_model = nullptr;
pinocchio::Data *g_data = nullptr;
Eigen::VectorXd *g_q = nullptr, *g_v = nullptr, *g_a = nullptr;

inline const Eigen::VectorXd &load(Eigen::VectorXd *dst, const double *src)
{
    for (int i = 0; i < PIN_NJ; ++i) {
        (*dst)[i] = src[i];
    }
    return *dst;
}
}  // namespace

extern "C" void bench_pin_init(void)
{
    if (g_model) {
        return;
    }
    g_model = new pinocchio::Model();
    pinocchio::JointIndex parent = 0;
    for (int j = 0; j < PIN_NJ; ++j) {
        Eigen::Matrix3d R;
        for (int a = 0; a < 3; ++a) {
            for (int b = 0; b < 3; ++b) {
                R(a, b) = pin_placement_R[j][3 * a + b];
            }
        }
        Eigen::Vector3d p(pin_placement_p[j][0], pin_placement_p[j][1], pin_placement_p[j][2]);
        Eigen::Vector3d c(pin_com[j][0], pin_com[j][1], pin_com[j][2]);
        Eigen::Matrix3d I;
        for (int a = 0; a < 3; ++a) {
            for (int b = 0; b < 3; ++b) {
                I(a, b) = pin_inertia[j][3 * a + b];
            }
        }
        const std::string name = "q" + std::to_string(j + 1);
        parent = g_model->addJoint(parent, pinocchio::JointModelRZ(), pinocchio::SE3(R, p), name);
        g_model->appendBodyToJoint(parent, pinocchio::Inertia(pin_mass[j], c, I),
                                   pinocchio::SE3::Identity());
    }
    g_model->gravity.linear(Eigen::Vector3d(pin_gravity[0], pin_gravity[1], pin_gravity[2]));
    g_data = new pinocchio::Data(*g_model);
    g_q = new Eigen::VectorXd(Eigen::VectorXd::Zero(PIN_NJ));
    g_v = new Eigen::VectorXd(Eigen::VectorXd::Zero(PIN_NJ));
    g_a = new Eigen::VectorXd(Eigen::VectorXd::Zero(PIN_NJ));
}

extern "C" void bench_pin_rnea(const double q[3], const double qd[3], const double qdd[3],
                               double tau[3])
{
    const Eigen::VectorXd &t = pinocchio::rnea(*g_model, *g_data, load(g_q, q), load(g_v, qd),
                                               load(g_a, qdd));
    for (int i = 0; i < PIN_NJ; ++i) {
        tau[i] = t[i];
    }
}

extern "C" void bench_pin_crba(const double q[3], double D[9])
{
    // crba fills the upper triangle; the wrapper writes the full matrix as the
    // kr6gen kernel does
    const Eigen::MatrixXd &M = pinocchio::crba(*g_model, *g_data, load(g_q, q));
    for (int i = 0; i < PIN_NJ; ++i) {
        for (int k = 0; k < PIN_NJ; ++k) {
            D[PIN_NJ * i + k] = i <= k ? M(i, k) : M(k, i);
        }
    }
}

extern "C" void bench_pin_gravity(const double q[3], double c[3])
{
    const Eigen::VectorXd &g = pinocchio::computeGeneralizedGravity(*g_model, *g_data,
                                                                    load(g_q, q));
    for (int i = 0; i < PIN_NJ; ++i) {
        c[i] = g[i];
    }
}

extern "C" int bench_pin_aba(const double q[3], const double qd[3], const double tau[3],
                             double qdd[3])
{
    const Eigen::VectorXd &a = pinocchio::aba(*g_model, *g_data, load(g_q, q), load(g_v, qd),
                                              load(g_a, tau));
    for (int i = 0; i < PIN_NJ; ++i) {
        qdd[i] = a[i];
    }
    return 0;
}

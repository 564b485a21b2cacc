// kr6gen benchmark: Pinocchio baselines for any serial arm (fixed source).
//
// The model is rebuilt at start-up from the data file bench/out/build/pin_model.c,
// which kr6gen/benchmarks/pin_arm.py writes from Pinocchio's own URDF parser
// (pinocchio.buildModelFromUrdf on the arm's URDF, or on the URDF kr6gen writes
// for a model file): joint by joint the parser's joint type, the joint placement,
// the body's mass, centre of mass and central inertia, and the end frame. So this
// file never changes with the arm, and Pinocchio, used header-only, is compiled
// once per set of flags (exactly the C kernels' flags) and cached.
//
// Each wrapper has the signature of the kr6gen f64 kernel it is compared with,
// and is called through the same benchmark loop. It copies its inputs into
// preallocated Eigen::VectorXd (Pinocchio's own vector type: handing it
// Eigen::Map views makes its API allocate temporaries on every call) and the
// result out of Pinocchio's Data, as a controller using Pinocchio would.
//
//   bench_pin_rnea      rnea                                   inverse_dynamics
//   bench_pin_crba      crba (upper triangle, mirrored)        mass_matrix
//   bench_pin_gravity   computeGeneralizedGravity              gravity
//   bench_pin_aba       aba                                    forward_dynamics
//   bench_pin_jacobian  computeFrameJacobian, LOCAL_WORLD_ALIGNED: rows 0-2 the
//                       end frame origin's velocity, 3-5 the angular velocity,
//                       both in the base frame                 geometric_jacobian
//   bench_pin_fk        forwardKinematics + updateFramePlacement: [R | p]
//                                                              fk_pose
//   bench_pin_regressor computeJointTorqueRegressor, its columns of the base
//                       parameters (pin_reg_cols, kr6gen's order: ten per link
//                       in Pinocchio's own order, then I_a, F_v, F_c, F_o per
//                       joint, whose columns are qdd_j, qd_j, sign(qd_j) and 1
//                       in row j)                              base_regressor
#if __has_include(<pinocchio/multibody.hpp>)
#include <pinocchio/multibody.hpp>  // Pinocchio 4
#else
#include <pinocchio/multibody/data.hpp>  // Pinocchio 3
#include <pinocchio/multibody/model.hpp>
#endif
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <string>

extern "C" {
extern const int pin_nj;
extern const int pin_type[];  // 0-2 RX RY RZ, 3-5 PX PY PZ, 6 revolute, 7 prismatic unaligned
extern const double pin_axis[][3];
extern const double pin_placement_R[][9];
extern const double pin_placement_p[][3];
extern const double pin_mass[];
extern const double pin_com[][3];
extern const double pin_inertia[][9];
extern const double pin_gravity[3];
extern const int pin_tip_parent;
extern const double pin_tip_R[9];
extern const double pin_tip_p[3];
extern const int pin_reg_r;       // base parameters (0: the arm has no base_regressor)
extern const int pin_reg_cols[];  // their columns in the standard parameter vector
}

namespace {
pinocchio::Model *g_model = nullptr;
pinocchio::Data *g_data = nullptr;
Eigen::VectorXd *g_q = nullptr, *g_v = nullptr, *g_a = nullptr;
pinocchio::Data::Matrix6x *g_J = nullptr;
pinocchio::FrameIndex g_tip = 0;
int g_n = 0;

inline const Eigen::VectorXd &load(Eigen::VectorXd *dst, const double *src)
{
    for (int i = 0; i < g_n; ++i) {
        (*dst)[i] = src[i];
    }
    return *dst;
}

pinocchio::SE3 se3(const double *R9, const double *p3)
{
    Eigen::Matrix3d R;
    for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b) {
            R(a, b) = R9[3 * a + b];
        }
    }
    return pinocchio::SE3(R, Eigen::Vector3d(p3[0], p3[1], p3[2]));
}

pinocchio::JointModel joint_model(int type, const double *axis)
{
    const Eigen::Vector3d ax(axis[0], axis[1], axis[2]);
    switch (type) {
    case 0: return pinocchio::JointModelRX();
    case 1: return pinocchio::JointModelRY();
    case 2: return pinocchio::JointModelRZ();
    case 3: return pinocchio::JointModelPX();
    case 4: return pinocchio::JointModelPY();
    case 5: return pinocchio::JointModelPZ();
    case 6: return pinocchio::JointModelRevoluteUnaligned(ax);
    default: return pinocchio::JointModelPrismaticUnaligned(ax);
    }
}
}  // namespace

extern "C" void bench_pin_init(void)
{
    if (g_model) {
        return;
    }
    g_n = pin_nj;
    g_model = new pinocchio::Model();
    pinocchio::JointIndex parent = 0;
    for (int j = 0; j < g_n; ++j) {
        Eigen::Vector3d c(pin_com[j][0], pin_com[j][1], pin_com[j][2]);
        Eigen::Matrix3d I;
        for (int a = 0; a < 3; ++a) {
            for (int b = 0; b < 3; ++b) {
                I(a, b) = pin_inertia[j][3 * a + b];
            }
        }
        const std::string name = "q" + std::to_string(j + 1);
        parent = g_model->addJoint(parent, joint_model(pin_type[j], pin_axis[j]),
                                   se3(pin_placement_R[j], pin_placement_p[j]), name);
        g_model->appendBodyToJoint(parent, pinocchio::Inertia(pin_mass[j], c, I),
                                   pinocchio::SE3::Identity());
    }
    g_tip = g_model->addFrame(pinocchio::Frame("tip", (pinocchio::JointIndex)pin_tip_parent,
                                               se3(pin_tip_R, pin_tip_p),
                                               pinocchio::OP_FRAME));
    g_model->gravity.linear(Eigen::Vector3d(pin_gravity[0], pin_gravity[1], pin_gravity[2]));
    g_data = new pinocchio::Data(*g_model);
    g_q = new Eigen::VectorXd(Eigen::VectorXd::Zero(g_n));
    g_v = new Eigen::VectorXd(Eigen::VectorXd::Zero(g_n));
    g_a = new Eigen::VectorXd(Eigen::VectorXd::Zero(g_n));
    g_J = new pinocchio::Data::Matrix6x(pinocchio::Data::Matrix6x::Zero(6, g_n));
}

extern "C" void bench_pin_rnea(const double *q, const double *qd, const double *qdd,
                               double *tau)
{
    const Eigen::VectorXd &t = pinocchio::rnea(*g_model, *g_data, load(g_q, q), load(g_v, qd),
                                               load(g_a, qdd));
    for (int i = 0; i < g_n; ++i) {
        tau[i] = t[i];
    }
}

extern "C" void bench_pin_crba(const double *q, double *D)
{
    // crba fills the upper triangle; the wrapper writes the full matrix as the
    // kr6gen kernel does
    const Eigen::MatrixXd &M = pinocchio::crba(*g_model, *g_data, load(g_q, q));
    for (int i = 0; i < g_n; ++i) {
        for (int k = 0; k < g_n; ++k) {
            D[g_n * i + k] = i <= k ? M(i, k) : M(k, i);
        }
    }
}

extern "C" void bench_pin_gravity(const double *q, double *c)
{
    const Eigen::VectorXd &g = pinocchio::computeGeneralizedGravity(*g_model, *g_data,
                                                                    load(g_q, q));
    for (int i = 0; i < g_n; ++i) {
        c[i] = g[i];
    }
}

extern "C" int bench_pin_aba(const double *q, const double *qd, const double *tau,
                             double *qdd)
{
    const Eigen::VectorXd &a = pinocchio::aba(*g_model, *g_data, load(g_q, q), load(g_v, qd),
                                              load(g_a, tau));
    for (int i = 0; i < g_n; ++i) {
        qdd[i] = a[i];
    }
    return 0;
}

extern "C" void bench_pin_jacobian(const double *q, double *J)
{
    pinocchio::computeFrameJacobian(*g_model, *g_data, load(g_q, q), g_tip,
                                    pinocchio::LOCAL_WORLD_ALIGNED, *g_J);
    for (int r = 0; r < 6; ++r) {
        for (int k = 0; k < g_n; ++k) {
            J[g_n * r + k] = (*g_J)(r, k);
        }
    }
}

extern "C" void bench_pin_fk(const double *q, double *T)
{
    pinocchio::forwardKinematics(*g_model, *g_data, load(g_q, q));
    const pinocchio::SE3 &M = pinocchio::updateFramePlacement(*g_model, *g_data, g_tip);
    for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b) {
            T[4 * a + b] = M.rotation()(a, b);
        }
        T[4 * a + 3] = M.translation()[a];
    }
}

extern "C" void bench_pin_regressor(const double *q, const double *qd, const double *qdd,
                                    double *Yb)
{
    const Eigen::MatrixXd &Y = pinocchio::computeJointTorqueRegressor(
        *g_model, *g_data, load(g_q, q), load(g_v, qd), load(g_a, qdd));
    const int r = pin_reg_r;
    for (int i = 0; i < g_n; ++i) {
        for (int c = 0; c < r; ++c) {
            const int k = pin_reg_cols[c];
            double y = 0.0;
            if (k < 10 * g_n) {
                y = Y(i, k);
            } else if ((k - 10 * g_n) / 4 == i) {
                const int kind = (k - 10 * g_n) % 4;
                y = kind == 0 ? qdd[i] : kind == 1 ? qd[i]
                    : kind == 2 ? (double)((qd[i] > 0.0) - (qd[i] < 0.0)) : 1.0;
            }
            Yb[r * i + c] = y;
        }
    }
}

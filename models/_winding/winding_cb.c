/* The winding current of a voltage-driven DC motor, integrated exactly over each physics
 * step: MuJoCo's user activation dynamics (mjcb_act_dyn) of the actuator that
 * models/winding.py writes into the gimbal's MJCF,
 *
 *   <general dyntype="user" actdim="3" actearly="true" gainprm="K"
 *            biastype="affine" biasprm="0 0 -K^2 g / R" ctrllimited="true" ctrlrange="-Vs Vs"
 *            dynprm="TAG E s q g g2 K R h 0"/>
 *
 * Winding (models/motor.py):  L di/dt = V - R i - K w,  torque = K i,  K = sqrt(Kt Ke)
 * (MuJoCo's dcmotor constant).  Over one physics step of length h the voltage V is held
 * (the control is a zero-order hold) and the joint rate w goes linearly from w0 (the step's
 * start) to w1 (its end).  With te = L / R, x = h / te, E = exp(-x), s = 1 - E, q = s / x,
 * u0 = (V - K w0) / R, the exact solution gives (docs/integration.md, eq. W1-W2):
 *
 *   mean current  ibar = q i0 + (1 - q) u0 - (K / R) g  (w1 - w0),  g  = 1/2 - (1 - q) / x
 *   end current   i1   = E i0 + s u0       - (K / R) g2 (w1 - w0),  g2 = 1 - q
 *
 * The force K ibar is the mean torque over the step.  Its w1 part, -(K^2 g / R) w1, is the
 * affine bias of the actuator, which the implicitfast integrator treats implicitly (exact
 * for a force linear in the velocity); the w1 part of i1 is applied at the next step, once
 * w1 is known (a deferred correction).  Activation slots, each set exactly by MuJoCo's
 * Euler update act += h act_dot (actearly: the force uses the updated value):
 *
 *   act[0] = i1 without its w1 correction,  act[1] = w at the step's start,
 *   act[2] = ibar without its w1 term (the force is K act[2] + bias).
 *
 * The control is clamped to ctrlrange as MuJoCo clamps its own (the amplifier's supply
 * limit); a non-finite control counts as 0, as MuJoCo zeroes bad controls.  Actuators
 * that are not ours (dynprm[0] != TAG or actdim != 3) are left alone (act_dot 0).
 * Only MuJoCo's headers are needed: no function of libmujoco is called.
 */
#include <math.h>
#include <mujoco/mujoco.h>

#define LOSIM_WINDING_TAG 7777.0

mjtNum losim_winding_act_dyn(const mjModel* m, const mjData* d, int id) {
  const mjtNum* p = m->actuator_dynprm + id * mjNDYN;
  int adr = m->actuator_actadr[id];
  if (p[0] != LOSIM_WINDING_TAG || m->actuator_actnum[id] != 3 || adr < 0) {
    return 0;
  }
  mjtNum E = p[1], s = p[2], q = p[3], g = p[4], g2 = p[5], K = p[6], R = p[7], h = p[8];
  int c = m->actuator_ctrladr[id];  /* controls, their limits: per control */
  mjtNum V = d->ctrl[c];
  if (!isfinite(V)) {
    V = 0;
  }
  if (!(m->opt.disableflags & mjDSBL_CLAMPCTRL) && m->actuator_ctrllimited[c]) {
    const mjtNum* r = m->actuator_ctrlrange + 2 * c;
    V = V < r[0] ? r[0] : (V > r[1] ? r[1] : V);
  }
  mjtNum w = d->actuator_velocity[m->actuator_outadr[id]];  /* per force output */
  const mjtNum* a = d->act + adr;
  mjtNum* ad = d->act_dot + adr;
  mjtNum i0 = a[0] - K / R * g2 * (w - a[1]);  /* the end current of the last step, corrected */
  mjtNum u0 = (V - K * w) / R;
  mjtNum i1 = E * i0 + s * u0;
  mjtNum ibar = q * i0 + (1 - q) * u0 + K / R * g * w;
  ad[0] = (i1 - a[0]) / h;
  ad[1] = (w - a[1]) / h;
  ad[2] = (ibar - a[2]) / h;
  return 0;
}

/* The callback's address, for mujoco.set_mjcb_act_dyn. */
void* losim_winding_ptr(void) { return (void*)losim_winding_act_dyn; }

#!/usr/bin/env python3
"""A block on a plane under tilted gravity in MuJoCo, with the exported scenes' contact settings
(elliptic cone, condim 3, solref 0.005 1, timestep 0.002 s): how far it moves in 2 s after 0.5 s of
settling, for impratio 1 and 10, against the Coulomb friction angle atan(mu). The rapier side is
the unit test physics::shake::tests::a_block_holds_below_the_friction_angle_and_slides_above_it.
Usage: .ci/venv/bin/python tools/friction_ramp_mujoco.py"""
import mujoco, numpy as np
def slip(impratio, tilt_deg, mu=0.5, T=2.0):
    xml=f"""<mujoco><option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="{impratio}"/>
<worldbody><geom type="plane" size="1 1 0.1" friction="{mu} 0 0" condim="3" solref="0.005 1"/>
<body pos="0 0 0.05"><freejoint/><geom type="box" size="0.05 0.05 0.05" mass="0.5" friction="{mu} 0 0" condim="3" solref="0.005 1"/></body></worldbody></mujoco>"""
    m=mujoco.MjModel.from_xml_string(xml); d=mujoco.MjData(m)
    t=np.radians(tilt_deg); m.opt.gravity[:]=(9.81*np.sin(t),0,-9.81*np.cos(t))
    for _ in range(int(0.5/m.opt.timestep)): mujoco.mj_step(m,d)
    p0=d.qpos[:3].copy()
    for _ in range(int(T/m.opt.timestep)): mujoco.mj_step(m,d)
    return np.linalg.norm(d.qpos[:3]-p0)
mu=0.5; crit=np.degrees(np.arctan(mu))
for imp in (1,10):
    print("impratio",imp, " ".join(f"{a:.0f}deg:{slip(imp,a)*1000:.2f}mm" for a in (10,20,24,25.5,27,30)), f"(Coulomb limit {crit:.1f} deg)")

<!--
  PUMA 560, joints 1-3 with the wrist (links 4-6) locked at zero and lumped onto link 3, in
  the conventions of the built-in model (sim_plant/puma560.py, DESIGN.md section 2), written
  for tde_control from published numbers (no mesh files). It is the rigid-body model that
  AKB's explicit model abbreviates: test/test_puma560_mjcf.py compares the two, and
  docs/robots.md says what differs and why.

  Sources:
  [AKB]  B. Armstrong, O. Khatib, J. Burdick, "The explicit dynamic model and inertial
         parameters of the PUMA 560 arm", IEEE ICRA 1986: modified Denavit-Hartenberg
         parameters (Craig's convention: link i is placed by Rx(alpha_i-1) Tx(a_i-1) Rz(q_i)
         Tz(d_i)), link masses, centres of mass r_i and principal inertias (about the centre
         of mass, along the axes of link frame i), as Robotics Toolbox's puma560akb model
         (P. Corke) transcribes them; the motor and drive-train inertias reflected to the
         joints (1.14, 4.71, 0.827) kg m^2 of AKB's table 5 (the total seen at the joint,
         larger than the rotor inertias Jm G^2 of puma560_6dof.xml).

  How the table becomes bodies: body "link<i>" sits at (a_i-1, -d_i sin alpha_i-1,
  d_i cos alpha_i-1) in its parent, turned by Rx(alpha_i-1); joint i turns it about its own
  z axis (Tz(d_i) runs along that axis, so it commutes with the joint's rotation). The
  inertial of link i is r_i with the principal inertias along the link's axes. Links 4-6
  have no joint: MuJoCo welds them to link 3, which is AKB's wrist locked at q4 = q5 = q6 = 0.
  With these frames q = 0 has the upper arm along +x and the forearm up, q2 > 0 lowers the
  upper arm, q3 = +90 deg stretches the forearm and the wrist centre is 0.1501 m to the +y
  side of the shoulder: the built-in model's conventions. Geoms are visual only (no contact,
  no mass). Joint ranges: none (the built-in model has none).
-->
<mujoco model="puma560_3dof">
  <compiler angle="degree"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>
  <default>
    <geom contype="0" conaffinity="0" mass="0" rgba="0.7 0.7 0.75 1"/>
    <joint type="hinge" axis="0 0 1" limited="false"/>
  </default>
  <worldbody>
    <geom name="pedestal" type="cylinder" fromto="0 0 -0.6604 0 0 -0.1" size="0.1"/>
    <!-- alpha0 = 0, a0 = 0, d1 = 0 [AKB]: frame 1 at the shoulder, z up -->
    <body name="link1">
      <joint name="joint1" armature="1.14"/>
      <!-- m1 = 0, Izz1 = 0.35 [AKB]. MuJoCo needs a mass and an inertia that satisfies the
           triangle inequality: 1 g on the axis and Ixx = Iyy = 0.175, which change nothing
           (link 1 only turns about its z axis, a mass on that axis does not move). -->
      <inertial pos="0 0 0" mass="0.001" diaginertia="0.175 0.175 0.35"/>
      <geom type="capsule" fromto="0 0 -0.1 0 0 0" size="0.08"/>
      <!-- alpha1 = -90 deg, a1 = 0, d2 = 0.2435 m [AKB] -->
      <body name="link2" pos="0 0.2435 0" axisangle="1 0 0 -90">
        <joint name="joint2" armature="4.71"/>
        <!-- m2 = 17.4 kg, r2 = (0.068, 0.006, -0.016) m, I2 = (0.130, 0.524, 0.539) [AKB] -->
        <inertial pos="0.068 0.006 -0.016" mass="17.4" diaginertia="0.13 0.524 0.539"/>
        <geom type="capsule" fromto="0 0 0 0.4318 0 0" size="0.07"/>
        <!-- alpha2 = 0, a2 = 0.4318 m, d3 = -0.0934 m [AKB] -->
        <body name="link3" pos="0.4318 0 -0.0934">
          <joint name="joint3" armature="0.827"/>
          <!-- m3 = 4.8 kg, r3 = (0, -0.070, 0.014) m, I3 = (0.066, 0.0125, 0.066) [AKB] -->
          <inertial pos="0 -0.070 0.014" mass="4.8" diaginertia="0.066 0.0125 0.066"/>
          <geom type="capsule" fromto="0 0 0 -0.0203 -0.4331 0" size="0.05"/>
          <!-- alpha3 = 90 deg, a3 = -0.0203 m, d4 = 0.4331 m [AKB]; no joint (q4 = 0) -->
          <body name="link4" pos="-0.0203 -0.4331 0" axisangle="1 0 0 90">
            <!-- m4 = 0.82 kg, r4 = (0, 0, -0.019) m, I4 = (1.8e-3, 1.8e-3, 1.3e-3) [AKB] -->
            <inertial pos="0 0 -0.019" mass="0.82" diaginertia="1.8e-3 1.8e-3 1.3e-3"/>
            <!-- alpha4 = -90 deg, a4 = 0, d5 = 0 [AKB]; no joint (q5 = 0) -->
            <body name="link5" axisangle="1 0 0 -90">
              <!-- m5 = 0.34 kg, r5 = 0, I5 = (0.3e-3, 0.3e-3, 0.4e-3) [AKB] -->
              <inertial pos="0 0 0" mass="0.34" diaginertia="0.3e-3 0.3e-3 0.4e-3"/>
              <geom type="sphere" size="0.04"/>
              <!-- alpha5 = 90 deg, a5 = 0, d6 = 0 [AKB]; no joint (q6 = 0) -->
              <body name="link6" axisangle="1 0 0 90">
                <!-- m6 = 0.09 kg, r6 = (0, 0, 0.032) m, I6 = (0.15e-3, 0.15e-3, 0.04e-3) [AKB] -->
                <inertial pos="0 0 0.032" mass="0.09" diaginertia="0.15e-3 0.15e-3 0.04e-3"/>
                <geom type="cylinder" fromto="0 0 0 0 0 0.05" size="0.02"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>

# YADE JCFpm counterpart of `grainlab bench bonded_rock` (docs/performance.md): the same jittered
# cubic lattice of spheres (spacing 0.99 d, d = 2 mm, radii 0.5 d x U[0.9, 1], jitter +-2% of the
# spacing), every pair within 0.1 d of touching bonded (interactionDetectionFactor at the first
# step), compressed between two frictionless platens at 0.1/s with free sides, Newton damping 0.7.
# Run: yade-batch is not needed:
#   SIDE=37 STEPS=200 yade -n -x bench/peers/yade_jcfpm_block.py
# Prints particle_steps_per_s over the timed steps (after a warm-up of a tenth, at least 10).
import os, random, time
from yade import utils

side = int(os.environ.get("SIDE", "22"))
steps = int(os.environ.get("STEPS", "200"))
d = 2e-3
h = 0.99 * d
random.seed(10000)
O.materials.append(JCFpmMat(type=1, density=2630, young=62e9, poisson=0.4, frictionAngle=radians(26.6),
                            tensileStrength=35e6, cohesion=350e6, label="rock"))
O.materials.append(FrictMat(young=62e9, poisson=0.4, frictionAngle=0, density=0, label="platen"))
spheres = []
for k in range(side):
    for j in range(side):
        for i in range(side):
            x = [(c + 0.5) * h + random.uniform(-0.02, 0.02) * h for c in (i, j, k)]
            spheres.append(utils.sphere(x, 0.5 * d * random.uniform(0.9, 1.0), material="rock"))
O.bodies.append(spheres)
span = side * h
zlo = min(b.state.pos[2] - b.shape.radius for b in O.bodies)
zhi = max(b.state.pos[2] + b.shape.radius for b in O.bodies)
big = 2 * span
bottom = utils.box((span / 2, span / 2, zlo - 0.5 * d), (big, big, 0.5 * d), fixed=True, material="platen")
top = utils.box((span / 2, span / 2, zhi + 0.5 * d), (big, big, 0.5 * d), fixed=True, material="platen")
ib, it = O.bodies.append([bottom, top])
v = 0.05 * span
O.bodies[ib].state.vel = Vector3(0, 0, v)
O.bodies[it].state.vel = Vector3(0, 0, -v)
gap = 1.1  # bonds between surfaces within 0.1 d: (r1 + r2) x 1.1 for d ~ 1.9 mm
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(aabbEnlargeFactor=gap, label="aabb"), Bo1_Box_Aabb()], verletDist=0.12 * d),
    InteractionLoop(
        [Ig2_Sphere_Sphere_ScGeom(interactionDetectionFactor=gap, label="geom"), Ig2_Box_Sphere_ScGeom()],
        [Ip2_JCFpmMat_JCFpmMat_JCFpmPhys(cohesiveTresholdIteration=1), Ip2_FrictMat_FrictMat_FrictPhys()],
        [Law2_ScGeom_JCFpmPhys_JointedCohesiveFrictionalPM(), Law2_ScGeom_FrictPhys_CundallStrack()],
    ),
    NewtonIntegrator(damping=0.7),
]
O.dt = 0.8 * utils.PWaveTimeStep()
O.step()
aabb.aabbEnlargeFactor = -1
geom.interactionDetectionFactor = -1
bonds = sum(1 for i in O.interactions if i.isReal and isinstance(i.phys, JCFpmPhys) and i.phys.isCohesive)
n = len(spheres)
warm = max(10, steps // 10)
O.run(warm, True)
t0 = time.time()
O.run(steps, True)
dt = time.time() - t0
rss = 0
with open("/proc/self/status") as f:
    for line in f:
        if line.startswith("VmHWM:"):
            rss = int(line.split()[1]) * 1024
print("yade JCFpm block: %d spheres, %d bonds (%.2f per particle), threads %d" % (n, bonds, bonds / n, O.numThreads))
print("particle_steps_per_s=%.6g particles=%d steps=%d threads=%d bytes_per_particle=%d" % (n * steps / dt, n, steps, O.numThreads, rss // n))

#!/usr/bin/env python3
"""Real clients open phantom-rs output (issue 4, `cargo xtask test` runs this).

Runs phantom-rs to make a uniform-lattice snapshot and a Sedov snapshot,
exports the Sedov one to PHANTOM's format, then checks, each against an
independent expectation:

* yt loads the snapshots as periodic GADGET-HDF5 boxes with the right particle
  count and total mass; its projected density of the uniform lattice is
  uniform to 1% (the exact answer is rho0 * L = 1);
* h5py sees every dataset docs/output-format.md documents, and nothing the
  docs do not;
* scikit-learn's KD-tree, with the M4 kernel written out here, recomputes
  SPH densities that match the snapshot's Density (to the h tolerance);
* sarracen reads the PHANTOM export: positions and h as written, its density
  from h matches ours, and its column density of the uniform lattice is
  rho0 * L to 1% away from the box edges (sarracen does not wrap periodic
  images);
* splash converts the PHANTOM export to ascii (`splash to ascii`) with the
  same positions and densities;
* sarracen and splash read the sink particles of a PHANTOM export (a cloud
  that formed a sink) as /PartType5 holds them;
* with --phantom-rs-mpi (the binary's MPI build): yt opens the two files a
  2-rank run writes (`uniform_00001.R.hdf5`) as one snapshot, the same
  particles as the one-process run's.

Usage: check_clients.py --phantom-rs BINARY --workdir DIR [--phantom-rs-mpi BINARY] [--require-all]
With --require-all a missing client is a failure, not a skip.
"""

import argparse
import re
import shutil
import subprocess
import sys
from pathlib import Path

try:
    import numpy as np
except ImportError:  # no scientific Python here: nothing can be checked
    print("interop: skipped (numpy is not installed; `cargo xtask interop-setup` makes a venv)")
    sys.exit(1 if "--require-all" in sys.argv else 0)

ROOT = Path(__file__).resolve().parents[2]
RESULTS = []


def check(name, ok, detail):
    RESULTS.append((name, ok, detail))
    print(f"  {'ok  ' if ok else 'FAIL'} {name}: {detail}", flush=True)


def sh(*args, cwd):
    out = subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, args))} failed:\n{out.stdout}\n{out.stderr}")
    return out


def make_outputs(binary, work):
    """A uniform cubic lattice (16^3, box [0,1]^3) and a Sedov blast (16^3, [-0.5,0.5]^3)."""
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    sh(binary, "setup", "uniform", "--resolution", "16", "-o", "uniform.toml", cwd=work)
    text = (work / "uniform.toml").read_text()
    text = re.sub(r"^end_time = .*$", "end_time = 0.001", text, flags=re.M)
    text = text.replace("# snapshot_every = 0.05", "snapshot_every = 0.001 #")
    text = text.replace('lattice = "close-packed"', 'lattice = "cubic"')
    (work / "uniform.toml").write_text(text)
    sh(binary, "run", "uniform.toml", "--output-dir", "out", cwd=work)
    sh(binary, "setup", "sedov", "--resolution", "16", "-o", "sedov.toml", cwd=work)
    text = (work / "sedov.toml").read_text()
    text = re.sub(r"^end_time = .*$", "end_time = 0.05", text, flags=re.M)
    text = text.replace("# snapshot_every = 0.05", "snapshot_every = 0.05 #")
    (work / "sedov.toml").write_text(text)
    sh(binary, "run", "sedov.toml", "--output-dir", "out", cwd=work)
    # An open, self-gravitating cloud in physical units (1 au, 1 msun).
    sh(binary, "setup", "evrard", "--resolution", "500", "-o", "evrard.toml", cwd=work)
    text = (work / "evrard.toml").read_text()
    text = re.sub(r"^end_time = .*$", "end_time = 0.01", text, flags=re.M)
    text += '\n[units]\nlength = "1 au"\nmass = "1 msun"\n'
    (work / "evrard.toml").write_text(text)
    sh(binary, "run", "evrard.toml", "--output-dir", "out", cwd=work)
    # The same cloud with sinks: one forms at its centre within a few steps.
    sh(binary, "setup", "evrard", "--resolution", "500", "-o", "sinks.toml", cwd=work)
    text = (work / "sinks.toml").read_text()
    text = re.sub(r"^name = .*$", 'name = "sinks"', text, flags=re.M)
    text = re.sub(r"^end_time = .*$", "end_time = 0.3", text, flags=re.M)
    text += "\n[sinks]\ndensity_threshold = 1.0\naccretion_radius = 0.3\n"
    (work / "sinks.toml").write_text(text)
    sh(binary, "run", "sinks.toml", "--output-dir", "out", cwd=work)
    out = work / "out"
    sh(binary, "convert", out / "sinks_00000.h5", "--to", "phantom", "-o", out / "sinks_00000", cwd=work)
    sh(binary, "convert", out / "sedov_00001.h5", "--to", "phantom", "-o", out / "sedov_00001", cwd=work)
    sh(binary, "convert", out / "uniform_00001.h5", "--to", "phantom", "-o", out / "uniform_00001", cwd=work)
    return out


def ours(path):
    import h5py

    with h5py.File(path, "r") as f:
        g = f["PartType0"]
        return {k: g[k][:] for k in g.keys()}, dict(f["Header"].attrs)


def documented_datasets():
    """The `/PartType0` datasets named in the field table of docs/output-format.md."""
    text = (ROOT / "docs" / "output-format.md").read_text()
    table = text.split("| dataset | shape | physics | meaning |", 1)[1].split("\n\n", 1)[0]
    names = {}
    for line in table.splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        for name in re.findall(r"`([A-Za-z.]+)`", cells[0]):
            if name.startswith("..."):
                name = previous + name[3:]
            previous = name
            names[name] = cells[2]
    return names


def check_h5py(out):
    import h5py

    documented = documented_datasets()
    for snap in ["uniform_00001.h5", "sedov_00001.h5"]:
        with h5py.File(out / snap, "r") as f:
            present = set(f["PartType0"].keys())
            undocumented = present - set(documented)
            always = {n for n, physics in documented.items() if physics == "always"}
            missing = always - present
            check(f"h5py {snap}", not undocumented and not missing and "Time" in f["Header"].attrs,
                  f"{len(present)} datasets; undocumented {sorted(undocumented)}, missing {sorted(missing)}")
    with h5py.File(out / "sedov_00001.h5", "r") as f:
        check("h5py sedov has u (adiabatic)", "InternalEnergy" in f["PartType0"], "InternalEnergy present")
        scene = f["Parameters/scene_toml"][:].tobytes().decode()
        check("h5py scene echo", 'type = "sedov"' in scene, "/Parameters/scene_toml holds the scene")


def check_yt(out):
    import yt

    yt.set_log_level(40)
    data, header = ours(out / "uniform_00001.h5")
    ds = yt.load(str(out / "uniform_00001.h5"))
    ad = ds.all_data()
    n = len(ad["PartType0", "Masses"])
    mass = float(ad["PartType0", "Masses"].sum().in_units("code_mass"))
    check("yt loads the uniform box", type(ds).__name__ == "GadgetHDF5Dataset" and all(ds.periodicity)
          and n == 4096 and abs(mass - data["Masses"].sum()) < 1e-12,
          f"{type(ds).__name__}, periodic {ds.periodicity}, N = {n}, M = {mass:.15f}")
    proj = ds.proj(("gas", "density"), "z")
    image = np.array(proj.to_frb(ds.domain_width[0], 64)["gas", "density"].in_units("code_mass/code_length**2"))
    spread = max(abs(image.max() - 1.0), abs(image.min() - 1.0))
    check("yt projected density of the lattice is uniform", spread < 0.01,
          f"Sigma in [{image.min():.5f}, {image.max():.5f}], exact 1 (max deviation {spread:.2e}, limit 1e-2)")
    # A box not starting at the origin: pass its bounds (DomainMin/DomainMax).
    _, h = ours(out / "sedov_00001.h5")
    box = np.array([h["DomainMin"], h["DomainMax"]]).T
    ds = yt.load(str(out / "sedov_00001.h5"), bounding_box=box)
    ad = ds.all_data()
    n = len(ad["PartType0", "Masses"])
    check("yt loads the Sedov box with bounding_box", n == 4096 and np.allclose(ds.domain_left_edge.d, box[:, 0]),
          f"N = {n}, left edge {ds.domain_left_edge.d}")
    # An open domain (BoxSize 0) in physical units: yt's GADGET frontend
    # takes /Units as its unit_base; the cloud is 1 msun.
    path = out / "evrard_00000.h5"
    data, _ = ours(path)
    import h5py
    with h5py.File(path, "r") as f:
        unit_base = {k: float(v) for k, v in f["Units"].attrs.items()}
    ds = yt.load(str(path), bounding_box=[[-3.0, 3.0]] * 3, unit_base=unit_base)
    ad = ds.all_data()
    msun = float(ad["PartType0", "Masses"].sum().in_units("Msun"))
    check("yt loads an open cloud in its physical units", len(ad["PartType0", "Masses"]) == len(data["Masses"])
          and abs(msun - 1.0) < 1e-5,
          f"N = {len(ad['PartType0', 'Masses'])}, M = {msun:.9f} Msun (1 msun; limit 1e-5: yt's Msun is "
          "1.98841586e33 g, the IAU nominal one phantom-rs uses 1.98840987e33, 3.0e-6 apart)")


def m4(q):
    """Cubic spline M4 in 3D with support 2h (Monaghan & Lattanzio 1985), sigma = 1/pi."""
    w = np.where(q < 1.0, 1.0 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2.0, 0.25 * (2.0 - q) ** 3, 0.0))
    return w / np.pi


def check_sklearn(out):
    from sklearn.neighbors import KDTree

    data, header = ours(out / "sedov_00001.h5")
    x, m, h, rho = data["Coordinates"], data["Masses"], data["SmoothingLengthH"], data["Density"]
    # Interior particles only: the tree knows no periodic images.
    interior = np.all(np.abs(x) < 0.5 - 2.0 * h[:, None], axis=1)
    tree = KDTree(x)
    idx = np.nonzero(interior)[0]
    neighbours, distances = tree.query_radius(x[idx], r=2.0 * h[idx], return_distance=True)
    recomputed = np.array([np.sum(m[j] * m4(d / h[i])) / h[i] ** 3 for i, j, d in zip(idx, neighbours, distances)])
    err = np.max(np.abs(recomputed / rho[idx] - 1.0))
    hfact = header["HFact"]
    consistency = np.max(np.abs(h[idx] / (hfact * (m[idx] / rho[idx]) ** (1 / 3)) - 1.0))
    # The h-rho iteration stops at |dh/h| < h_tolerance (1e-4), so the sum
    # may differ from rho = m (hfact/h)^3 by up to 3 x 1e-4.
    check("scikit-learn recomputes the SPH density", err < 3e-4 and consistency < 1e-12,
          f"{len(idx)} interior particles: max |rho_sklearn/rho - 1| = {err:.1e} (limit 3e-4), "
          f"max |h/(hfact (m/rho)^(1/3)) - 1| = {consistency:.1e} (limit 1e-12)")


def check_sarracen(out):
    import sarracen

    data, _ = ours(out / "sedov_00001.h5")
    sdf = sarracen.read_phantom(str(out / "sedov_00001"))
    same_x = np.array_equal(sdf[["x", "y", "z"]].to_numpy(), data["Coordinates"])
    h_err = np.max(np.abs(sdf["h"].to_numpy() / data["SmoothingLengthH"] - 1.0))
    sdf.calc_density()
    rho_err = np.max(np.abs(sdf["rho"].to_numpy() / data["Density"] - 1.0))
    check("sarracen reads the PHANTOM export", same_x and h_err < 1e-7 and rho_err < 1e-6,
          f"positions identical: {same_x}; max |h/h - 1| = {h_err:.1e} (real*4); max |rho/rho - 1| = {rho_err:.1e}")
    uniform = sarracen.read_phantom(str(out / "uniform_00001"))
    uniform.calc_density()
    pixels = 64
    grid = sarracen.interpolate.interpolate_3d_proj(uniform, "rho", x_pixels=pixels, y_pixels=pixels,
                                                    xlim=(0.0, 1.0), ylim=(0.0, 1.0))
    grid = np.asarray(grid)
    edge = int(np.ceil(2.0 * uniform["h"].max() * pixels)) + 1
    inner = grid[edge:-edge, edge:-edge]
    spread = np.max(np.abs(inner - 1.0))
    check("sarracen column density of the lattice", spread < 0.01,
          f"Sigma in [{inner.min():.5f}, {inner.max():.5f}] over {inner.shape} interior pixels, exact 1 "
          f"(max deviation {spread:.2e}, limit 1e-2)")


def our_sinks(path):
    import h5py

    with h5py.File(path, "r") as f:
        g = f["PartType5"]
        return {k: g[k][:] for k in g.keys()}


def check_sarracen_sinks(out):
    import sarracen

    sinks = our_sinks(out / "sinks_00000.h5")
    gas, read = sarracen.read_phantom(str(out / "sinks_00000"))
    columns = {"Coordinates": ["x", "y", "z"], "Velocities": ["vx", "vy", "vz"], "Spin": ["spinx", "spiny", "spinz"],
               "Masses": ["m"], "AccretionRadius": ["h"]}
    same = {name: np.array_equal(read[tags].to_numpy().reshape(sinks[name].shape), sinks[name])
            for name, tags in columns.items()}
    check("sarracen reads the sinks of a PHANTOM export", len(read) == len(sinks["Masses"]) > 0 and all(same.values()),
          f"{len(read)} sink(s) beside {len(gas)} gas particles; identical to /PartType5: {same}")


def check_splash(out):
    sh("splash", "to", "ascii", "sedov_00001", cwd=out)
    table = np.loadtxt(out / "sedov_00001.ascii", comments="#")
    header = [l for l in (out / "sedov_00001.ascii").read_text().splitlines() if l.startswith("#")][-1]
    # Labels are 24-character fields (and may contain spaces: "particle mass").
    body = header[1:]
    columns = [body[k:k + 24].strip() for k in range(0, len(body), 24)]
    col = {name: columns.index(name) for name in ["x", "y", "z", "density"]}
    data, _ = ours(out / "sedov_00001.h5")
    x_err = np.max(np.abs(table[:, [col["x"], col["y"], col["z"]]] - data["Coordinates"]))
    rho_err = np.max(np.abs(table[:, col["density"]] / data["Density"] - 1.0))
    check("splash to ascii of the PHANTOM export", table.shape[0] == 4096 and x_err < 1e-14 and rho_err < 1e-6,
          f"{table.shape[0]} rows; max |dx| = {x_err:.1e}; max |rho/rho - 1| = {rho_err:.1e}")
    # Sinks: splash lists them after the gas as type 3, h the accretion radius.
    sh("splash", "to", "ascii", "sinks_00000", cwd=out)
    table = np.atleast_2d(np.loadtxt(out / "sinks_00000.ascii", comments="#"))
    sinks = our_sinks(out / "sinks_00000.h5")
    gas = len(ours(out / "sinks_00000.h5")[0]["Masses"])
    rows = table[gas:]
    written = np.column_stack([sinks["Coordinates"], sinks["Masses"], sinks["AccretionRadius"]])
    # splash prints 16 significant digits: equal to 1e-15.
    error = np.max(np.abs(rows[:, 0:5] - written) / np.abs(written)) if rows.shape == (len(written), table.shape[1]) \
        else np.inf
    check("splash lists the sinks of a PHANTOM export",
          len(written) > 0 and np.all(rows[:, -1] == 3) and error < 1e-15,
          f"{table.shape[0]} rows: {gas} gas, {rows.shape[0]} sink(s) of type {rows[:, -1].tolist()}; "
          f"x, m, r_acc as written to {error:.1e} (limit 1e-15, splash's 16 digits)")


def check_yt_multifile(out, mpi_binary):
    """A 2-rank run of the uniform box: yt reads its two files as one."""
    import yt

    yt.set_log_level(40)
    work = out.parent
    args = ["mpirun", "--oversubscribe", "-np", "2"]
    if shutil.which("id") and subprocess.run(["id", "-u"], capture_output=True, text=True).stdout.strip() == "0":
        args.append("--allow-run-as-root")
    sh(*args, mpi_binary, "run", "uniform.toml", "--output-dir", "out-mpi", "--threads", "1", cwd=work)
    first = work / "out-mpi" / "uniform_00001.0.hdf5"
    ds = yt.load(str(first))
    ad = ds.all_data()
    ids = np.array(ad["PartType0", "ParticleIDs"]).astype(np.int64)
    mass = float(ad["PartType0", "Masses"].sum().in_units("code_mass"))
    data, _ = ours(out / "uniform_00001.h5")
    same = (len(ids) == 4096 and len(np.unique(ids)) == 4096 and ds.parameters["NumFiles"] == 2
            and abs(mass - data["Masses"].sum()) < 1e-12)
    check("yt loads a 2-rank run's two files as one snapshot", same,
          f"{type(ds).__name__}, NumFiles {ds.parameters['NumFiles']}, N = {len(ids)} "
          f"({len(np.unique(ids))} distinct ids), M = {mass:.15f}")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--phantom-rs", required=True, type=Path)
    parser.add_argument("--workdir", required=True, type=Path)
    parser.add_argument("--phantom-rs-mpi", type=Path)
    parser.add_argument("--require-all", action="store_true")
    args = parser.parse_args()
    out = make_outputs(args.phantom_rs.resolve(), args.workdir.resolve())
    clients = [("h5py", "h5py", check_h5py), ("yt", "yt", check_yt), ("scikit-learn", "sklearn", check_sklearn),
               ("sarracen", "sarracen", check_sarracen), ("sarracen sinks", "sarracen", check_sarracen_sinks),
               ("splash", None, check_splash)]
    if args.phantom_rs_mpi is not None:
        mpi = args.phantom_rs_mpi.resolve()
        clients.append(("yt multi-file", "yt", lambda out: check_yt_multifile(out, mpi)))
    skipped = []
    for name, module, run in clients:
        try:
            if module is not None:
                __import__(module)
            elif shutil.which("splash") is None:
                raise ImportError("splash not on PATH (Debian package `splash`)")
        except ImportError as e:
            skipped.append(f"{name} ({e})")
            continue
        try:
            run(out)
        except Exception as e:  # a client that crashes is a failed check, named
            check(name, False, f"raised {type(e).__name__}: {e}")
    failed = [r for r in RESULTS if not r[1]]
    print(f"interop: {len(RESULTS) - len(failed)} of {len(RESULTS)} checks passed"
          + (f"; skipped: {', '.join(skipped)}" if skipped else ""))
    if failed or (skipped and args.require_all):
        sys.exit(1)


if __name__ == "__main__":
    main()

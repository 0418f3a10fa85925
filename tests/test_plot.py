"""Figures of a run (zero stresses left out of log axes, walls and a box-high colour bar on the
packing, the contact-force network, figures of an interrupted run) and the compressed VTU
frames."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import h5py
import matplotlib
import meshio
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

import grancd  # noqa: E402
from grancd import plot  # noqa: E402
from grancd.io import frame_arrays, write_frame  # noqa: E402
from grancd.observe import force_bearing  # noqa: E402

CLI = [sys.executable, "-m", "grancd.cli"]


@pytest.fixture(scope="module")
def smoke_dir(tmp_path_factory):
    """A finished smoke run (16 disks, a frame every 5 outputs), without its figures."""
    out = tmp_path_factory.mktemp("plot") / "smoke"
    grancd.Simulation(grancd.Config.preset("smoke"), out).run()
    return out


@pytest.fixture(scope="module")
def states(smoke_dir):
    return plot._RunStates(grancd.load(smoke_dir))


def test_zero_stresses_are_left_out_of_the_log_axes() -> None:
    """Outputs at zero (or negative) wall stress are not drawn; the others are drawn as they
    are (main drew them all, the zeros as a band at 1e-9)."""
    e_star = 2.0e5
    top = np.array([0.0, 0.0, 3.0, 40.0, 500.0, 0.0, 6000.0])
    bottom = np.array([0.0, -1.0, 0.0, 20.0, 400.0, 5000.0, 6000.0])
    series = {"phi": np.linspace(0.7, 0.9, 7), "strain": np.linspace(0, 0.2, 7)}
    series |= {"sigma_yy_top": top, "sigma_yy_bottom": bottom}
    fig = plot.stress_figure(series, "phi", e_star, "caption")
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    lines = {line.get_label().split()[0]: line for line in ax.get_lines()}
    for wall, stress in (("top", top), ("bottom", bottom)):
        y = np.asarray(lines[wall].get_ydata(), dtype=float)
        drawn = np.isfinite(y)
        np.testing.assert_array_equal(drawn, stress > 0)
        np.testing.assert_allclose(y[drawn], stress[stress > 0] / e_star, rtol=1e-15)
        assert f"{int((stress <= 0).sum())} outputs at 0 left out" in lines[wall].get_label()
    assert "Φ" in ax.get_xlabel() and "E*" in ax.get_ylabel()
    plt.close(fig)


def _box_in_figure(ax, width: float, height: float) -> np.ndarray:
    """The box's corners (0, 0) and (width, height) in figure coordinates."""
    corners = ax.transData.transform([(0.0, 0.0), (width, height)])
    return ax.figure.transFigure.inverted().transform(corners)


def test_packing_figure_draws_the_walls_and_a_box_high_colour_bar(states) -> None:
    run = states.run
    k = states.latest
    width, height = states.box[0], states.height(k)
    # the top wall of the checkpoint's state is where the series puts it
    assert states.system.walls()[1, 0, 1] == pytest.approx(height, rel=1e-12)
    e_star = run.config.material().E_star
    fig, bar = plot.packing_figure(frame_arrays(states.system), width, height, e_star, "t")
    ax = fig.axes[0]
    walls = [
        line
        for line in ax.get_lines()
        if np.allclose(line.get_xdata(), [0, width, width, 0, 0])
        and np.allclose(line.get_ydata(), [0, 0, height, height, 0])
    ]
    assert len(walls) == 1  # the four walls, one closed line
    fig.canvas.draw()
    (x0, y0), (x1, y1) = _box_in_figure(ax, width, height)
    bar_box = bar.ax.get_position()
    # measured: equal to round-off; main's bar was about twice the box's height
    assert bar_box.height == pytest.approx(y1 - y0, rel=0.02)
    assert bar_box.y0 == pytest.approx(y0, abs=0.01 * (y1 - y0))
    assert bar_box.x0 > x1
    plt.close(fig)


def _pair_forces(contacts) -> dict[tuple, float]:
    """Normal force per force-bearing particle pair or (particle, wall) pair, summed over the
    contact nodes, by a plain loop."""
    total: dict[tuple, float] = {}
    bearing = force_bearing(contacts["force_n"])
    for i in np.flatnonzero(bearing):
        p, q, w = (int(contacts[k][i]) for k in ("candidate", "antagonist", "wall"))
        key = ("wall", p, w) if q < 0 else ("pair", min(p, q), max(p, q))
        total[key] = total.get(key, 0.0) + float(contacts["force_n"][i])
    return total


def test_force_network_line_widths_are_proportional_to_normal_forces(states) -> None:
    k = states.latest
    snap = states.snapshot(k)
    with h5py.File(states.run.path / "results.h5") as h5:
        g = h5[f"output_{k:06d}/contacts"]
        contacts = {name: g[name][()] for name in ("candidate", "antagonist", "wall", "force_n")}
    expected = _pair_forces(contacts)
    assert sum(key[0] == "wall" for key in expected) >= 4  # walls carry the load too
    fig = plot.force_network_figure(snap, "t")
    (network,) = [c for c in fig.axes[0].collections if isinstance(c, LineCollection)]
    widths = np.asarray(network.get_linewidths())
    assert len(widths) == len(expected)
    forces = np.array(sorted(expected.values()))
    np.testing.assert_allclose(
        np.sort(widths), plot.NETWORK_MAX_WIDTH * forces / forces.max(), rtol=1e-12
    )
    # particle pairs join the two centres (mean of the boundary nodes)
    centres = np.array([b.mean(axis=0) for b in snap.boundaries])
    segments, _ = plot.contact_network(snap)
    pairs = sorted(key[1:] for key in expected if key[0] == "pair")
    np.testing.assert_allclose(
        segments[: len(pairs)],
        np.stack([centres[[p for p, _ in pairs]], centres[[q for _, q in pairs]]], axis=1),
        rtol=1e-12,
    )
    plt.close(fig)


def test_force_network_at_a_chosen_phi_is_drawn_from_that_outputs_frame(states) -> None:
    """``network_phi`` picks the output with node positions nearest each Φ (here the frame of
    output 10); a Φ no output with positions comes near is left out with a note."""
    run = states.run
    assert 10 in states.outputs_with_positions() and 11 not in states.outputs_with_positions()
    frame = meshio.read(run.path / "frames" / "frame_000010.vtu")
    np.testing.assert_array_equal(states.positions(10), frame.points[:, :2])
    phi = float(run.series["phi"][10])
    notes: list[str] = []
    written = plot.plot_run(run.path, network_phi=[phi, 0.99], note=notes.append)
    names = [p.name for p in written]
    assert f"force_network_{phi:.3f}.png" in names
    assert "force_network_0.990.png" not in names
    assert len(notes) == 1 and "no force network at Φ = 0.990" in notes[0]
    with pytest.raises(grancd.ConfigError, match="network_phi"):
        plot.plot_run(run.path, network_phi=[1.5])


def test_plot_of_an_interrupted_run_draws_its_latest_state(tmp_path) -> None:
    """SIGTERM stops the run after a checkpoint; `grancd plot` draws the packing and the force
    network of that checkpoint (main: 'no packing picture: the run has not finished')."""
    out = tmp_path / "stopped"
    proc = subprocess.Popen(
        [*CLI, "run", "--preset", "smoke", "--out", str(out), "--quiet", "--no-plot"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    t0 = time.time()
    while not _outputs_written(out) >= 12:
        assert proc.poll() is None and time.time() - t0 < 300
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGTERM)
    proc.wait(timeout=60)
    assert json.loads((out / "status.json").read_text())["status"] == "interrupted"
    done = subprocess.run([*CLI, "plot", str(out)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "no packing picture" not in done.stdout
    for name in ("packing", "force_network"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 10_000
    states = plot._RunStates(grancd.load(out))
    checkpoint = np.load(out / "checkpoint" / "state.npz")
    progress = json.loads(bytes(checkpoint["progress"]).decode())
    assert states.latest == progress["output"] - 1 >= 11


def _outputs_written(out) -> int:
    try:
        return int(json.loads((out / "status.json").read_text()).get("outputs", 0))
    except (FileNotFoundError, json.JSONDecodeError):
        return 0


def test_frames_are_compressed_and_read_back(states, tmp_path) -> None:
    """A frame reads back with positions exact and fields to single precision, and is smaller
    than the double-precision frame main wrote (zlib too) by at least a quarter (about 40 % is
    measured). Measured on final states:
    100 disks of the paper's resolution 1.94 MB against 3.25 MB (6.43 MB uncompressed); the
    quick preset 163 kB against 268 kB (522 kB)."""
    system = states.system
    path = tmp_path / "frame.vtu"
    write_frame(path, system)
    back = meshio.read(path)
    a = frame_arrays(system)
    np.testing.assert_array_equal(back.points[:, :2], a["points"])
    np.testing.assert_array_equal(back.cells_dict["triangle"], a["triangles"])
    np.testing.assert_allclose(
        back.point_data["displacement"][:, :2],
        a["displacement"],
        rtol=1e-6,
        atol=1e-7 * np.abs(a["displacement"]).max(),
    )
    np.testing.assert_array_equal(back.point_data["particle"], a["node_particle"])
    scale = np.abs(a["cauchy"]).max()
    assert scale > 0
    np.testing.assert_allclose(back.cell_data["cauchy"][0], a["cauchy"], atol=1e-6 * scale)
    np.testing.assert_allclose(back.cell_data["J"][0], a["J"], rtol=1e-6)
    np.testing.assert_array_equal(back.cell_data["particle"][0], a["cell_particle"])
    double = meshio.Mesh(
        back.points,
        [("triangle", a["triangles"])],
        point_data={
            "displacement": back.point_data["displacement"].astype(float),
            "particle": a["node_particle"],
        },
        cell_data={"cauchy": [a["cauchy"]], "J": [a["J"]], "particle": [a["cell_particle"]]},
    )
    sizes = {}
    for name, compression in (("zlib", "zlib"), ("raw", None)):
        meshio.vtu.write(tmp_path / f"{name}.vtu", double, binary=True, compression=compression)
        sizes[name] = (tmp_path / f"{name}.vtu").stat().st_size
    size = path.stat().st_size
    assert size < 0.75 * sizes["zlib"] < 0.75 * sizes["raw"]


def test_z_without_rattlers_is_drawn_only_where_there_is_a_backbone() -> None:
    """While all N particles are rattlers the series stores Z* = 0; the figure leaves it out."""
    series = {
        "phi": np.array([0.80, 0.81, 0.82, 0.83]),
        "z_no_rattlers": np.array([0.0, 0.0, 3.6, 3.9]),
        "n_rattlers": np.array([150.0, 150.0, 31.0, 12.0]),
    }
    phi, z = plot.backbone_z(series, 150)
    np.testing.assert_array_equal(phi, [0.82, 0.83])
    np.testing.assert_array_equal(z, [3.6, 3.9])

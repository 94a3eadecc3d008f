"""The world figure of ``sar-uav world --png``: 3D terrain and obstacles, and one coverage map per band.

Left: the terrain surface, the obstacle columns (bars, clipped at the ceiling; the ones that
reach it are drawn dark, as they cannot be overflown), the base-station mast and the take-off
cell, as in the paper's Fig. 2 and Fig. 6. Right: the SNR of each band in the horizontal layer
of cells at the chosen altitude, with the cells below the SNR threshold (outage) in red and
solid cells in grey.

A world whose flight band follows the ground (``world.min_agl_m`` > 0, e.g. ridge-5km) has no
horizontal layer to show: the left panel is then a hillshade of the terrain with contours, and
each coverage map shows, over that hillshade, the SNR of every column's lowest flyable cell
(the band's floor, where the ridges shadow the valleys most).
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402
from matplotlib.colors import LightSource, ListedColormap  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from sar_core.radio_map import RadioMap  # noqa: E402
from sar_core.world import World  # noqa: E402

# Surface points per axis drawn in 3D: enough to show the relief, few enough to render fast.
SURFACE_POINTS = 50
OUTAGE_COLOUR = "#d62728"
OBSTACLE_GREEN = (0.35, 0.65, 0.35, 1.0)
CEILING_GREEN = (0.2, 0.3, 0.2, 1.0)
SOLID_GREY = "0.6"


def render_world_png(
    path: str | os.PathLike[str],
    world: World,
    radio_maps: Mapping[float, RadioMap],
    layer_k: int,
    flyable: npt.NDArray[np.bool_],
    title: str,
    scenario_f_mhz: float | None = None,
) -> None:
    """Write the figure to ``path`` (PNG).

    Args:
        radio_maps: band (MHz) -> radio map of ``world``; drawn in that order, up to four.
        layer_k: index of the horizontal cell layer of the coverage maps.
        flyable: bool [nx, ny, nz], the cells counted in each band's outage share.
        title: first line of the figure title.
        scenario_f_mhz: the scenario's own band, marked in its panel's title.
    """
    fig = plt.figure(figsize=(18, 9), layout="constrained")
    outer = fig.add_gridspec(1, 2, width_ratios=[1.05, 1.0])
    follows_ground = world.config.min_agl_m > 0.0
    if follows_ground:
        _draw_hillshade(fig.add_subplot(outer[0]), world, contours=True)
    else:
        _draw_3d(fig.add_subplot(outer[0], projection="3d", computed_zorder=False), world)
    maps_spec = outer[1].subgridspec(2, 2)
    axes = [fig.add_subplot(maps_spec[n // 2, n % 2]) for n in range(min(4, len(radio_maps)))]
    image = None
    floor_k = band_floor_k(world)
    vmin, vmax = _common_range([_band_floor(m.snr_db, floor_k) for m in radio_maps.values()]
                               if follows_ground else [m.snr_db[:, :, layer_k] for m in radio_maps.values()])
    for ax, (f_mhz, radio_map) in zip(axes, radio_maps.items(), strict=False):
        mine = f_mhz == scenario_f_mhz
        if follows_ground:
            image = _draw_band_coverage(ax, world, radio_map, floor_k, flyable, mine, vmin, vmax)
        else:
            image = _draw_coverage(ax, world, radio_map, layer_k, flyable, mine, vmin, vmax)
    if image is not None:
        fig.colorbar(image, ax=axes, shrink=0.8, label="SNR (dB)")
    altitude_m = (layer_k + 0.5) * world.grid.cell_size_m
    threshold_db = next(iter(radio_maps.values())).config.snr_threshold_db if radio_maps else float("nan")
    where = (f"the lowest flyable cell of each column (band {world.config.min_agl_m:g}-"
             f"{world.config.max_agl_m:g} m above the ground), over the hillshade"
             if follows_ground else f"the cells centred at {altitude_m:g} m altitude")
    fig.suptitle(
        f"{title}\ncoverage maps: SNR of {where}; "
        f"red = outage (SNR < {threshold_db:g} dB), grey = solid cell",
        fontsize=13,
    )
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _draw_3d(ax, world: World) -> None:
    grid = world.grid
    cfg = grid.config
    c = grid.cell_size_m
    nx, ny, _ = grid.shape
    ground = world.ground_height_m
    step = max(1, max(nx, ny) // SURFACE_POINTS)
    xs = (np.arange(0, nx, step) + 0.5) * c
    ys = (np.arange(0, ny, step) + 0.5) * c
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    ax.plot_surface(gx, gy, ground[::step, ::step], cmap="YlOrBr", alpha=0.55, linewidth=0,
                    antialiased=False, zorder=1)

    heights = world.obstacle_height_m if world.obstacle_height_m is not None else np.zeros((nx, ny))
    ii, jj = np.nonzero(heights > 0)
    if ii.size:
        base = ground[ii, jj]
        top = np.minimum(base + heights[ii, jj], cfg.max_altitude_m)
        over = base + heights[ii, jj] >= cfg.max_altitude_m
        colours = np.where(over[:, None], np.array([CEILING_GREEN]), np.array([OBSTACLE_GREEN]))
        ax.bar3d(ii * c, jj * c, base, c, c, top - base, color=colours, shade=True, linewidth=0, zsort="max")

    bs = world.bs_position_m
    bs_ground = bs[2] - world.config.bs_antenna_height_m
    # Drawn after the obstacles with computed_zorder off, so that the mast and the take-off
    # stay visible through the columns in front of them.
    ax.plot([bs[0], bs[0]], [bs[1], bs[1]], [bs_ground, bs[2]], color="red", linewidth=4, zorder=10)
    ax.scatter([bs[0]], [bs[1]], [bs[2]], marker="^", s=160, color="red", edgecolor="black", zorder=11,
               label=f"base station ({bs[0]:g}, {bs[1]:g}, {bs[2]:.0f} m)")
    take = grid.cell_center_m(world.takeoff_cell)
    ax.scatter([take[0]], [take[1]], [take[2]], marker="o", s=120, color="deepskyblue", edgecolor="black",
               zorder=11, label=f"take-off cell {tuple(world.takeoff_cell)}")
    ax.set_xlim(0, cfg.size_x_m)
    ax.set_ylim(0, cfg.size_y_m)
    ax.set_zlim(0, max(cfg.max_altitude_m, float(bs[2])))
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_zlabel("z up (m)")
    ax.view_init(elev=38, azim=-60)
    ax.set_box_aspect((cfg.size_x_m, cfg.size_y_m, max(cfg.max_altitude_m, float(bs[2])) * 2.5))
    handles, _ = ax.get_legend_handles_labels()
    handles += [Patch(color=OBSTACLE_GREEN, label="obstacle column"),
                Patch(color=CEILING_GREEN, label="obstacle up to the ceiling")]
    ax.legend(handles=handles, loc="upper left", fontsize=9)
    ax.set_title(f"terrain and obstacles ({int(ii.size)} columns)")


def band_floor_k(world: World) -> npt.NDArray[np.int64]:
    """int64 [nx, ny]: the lowest flyable cell of each column, -1 where the column has none."""
    free = ~world.occupied
    return np.where(free.any(axis=2), np.argmax(free, axis=2), -1)


def _band_floor(values: npt.NDArray[np.floating], floor_k: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
    picked = np.take_along_axis(values, np.maximum(floor_k, 0)[:, :, None], axis=2)[:, :, 0]
    return np.where(floor_k >= 0, picked, np.nan)


def _draw_hillshade(ax, world: World, contours: bool, alpha: float = 1.0) -> None:
    """The ground lit from the north-west (matplotlib's LightSource), x east and y north."""
    cfg = world.grid.config
    extent = (0.0, cfg.size_x_m, 0.0, cfg.size_y_m)
    ground = world.ground_height_m.T
    # hillshade takes row 0 as the top (north); our rows run south to north, so flip and back.
    shade = LightSource(azdeg=315, altdeg=45).hillshade(
        ground[::-1], vert_exag=1.0, dx=world.grid.cell_size_m, dy=world.grid.cell_size_m)[::-1]
    ax.imshow(shade, origin="lower", extent=extent, cmap="gray", vmin=0.0, vmax=1.0, alpha=alpha,
              interpolation="bilinear")
    if contours:
        c = world.grid.cell_size_m
        x = (np.arange(ground.shape[1]) + 0.5) * c
        y = (np.arange(ground.shape[0]) + 0.5) * c
        lines = ax.contour(x, y, ground, levels=10, colors="saddlebrown", linewidths=0.6)
        ax.clabel(lines, fmt="%.0f m", fontsize=7)
        _mark_sites(ax, world)
        origin = world.config.origin
        where = "" if origin is None else f" (+{origin.alt_m:g} m AMSL)"
        ax.set_title(f"terrain above z = 0{where}, hillshade lit from the north-west", fontsize=11)
        ax.set_xlabel("x east (m)")
        ax.set_ylabel("y north (m)")
        ax.set_aspect("equal")


def _mark_sites(ax, world: World) -> None:
    bs = world.bs_position_m
    take = world.grid.cell_center_m(world.takeoff_cell)
    ax.plot(bs[0], bs[1], marker="^", markersize=11, color="red", markeredgecolor="black", linestyle="none")
    ax.plot(take[0], take[1], marker="o", markersize=9, color="deepskyblue", markeredgecolor="black",
            linestyle="none")


def _draw_band_coverage(ax, world: World, radio_map: RadioMap, floor_k: npt.NDArray[np.int64], flyable,
                        is_scenario_band: bool, vmin: float, vmax: float):
    cfg = world.grid.config
    extent = (0.0, cfg.size_x_m, 0.0, cfg.size_y_m)
    _draw_hillshade(ax, world, contours=False)
    snr = np.ma.masked_invalid(_band_floor(radio_map.snr_db, floor_k).T)
    cmap = plt.get_cmap("viridis").with_extremes(bad=SOLID_GREY)
    image = ax.imshow(snr, origin="lower", extent=extent, cmap=cmap, vmin=vmin, vmax=vmax, alpha=0.7,
                      interpolation="nearest")
    with np.errstate(invalid="ignore"):
        outage = (_band_floor(radio_map.snr_db, floor_k) < radio_map.config.snr_threshold_db).T
    ax.imshow(np.ma.masked_where(~outage, outage), origin="lower", extent=extent, alpha=0.8,
              cmap=ListedColormap([OUTAGE_COLOUR]), interpolation="nearest")
    _mark_sites(ax, world)
    columns = int(np.count_nonzero(floor_k >= 0))
    floor_share = float(outage.sum()) / columns if columns else 0.0
    band = f"{radio_map.config.f_mhz:g} MHz" + (" (scenario band)" if is_scenario_band else "")
    ax.set_title(f"{band}\noutage: {radio_map.outage_share(flyable):.1%} flyable, "
                 f"{floor_share:.1%} band floor", fontsize=10)
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_aspect("equal")
    return image


def _common_range(layers) -> tuple[float, float]:
    values = np.concatenate([np.asarray(layer).ravel() for layer in layers])
    values = values[np.isfinite(values)]
    if values.size == 0:
        return 0.0, 1.0
    return float(np.percentile(values, 1)), float(np.percentile(values, 99))


def _draw_coverage(ax, world: World, radio_map: RadioMap, layer_k: int, flyable, is_scenario_band: bool,
                   vmin: float, vmax: float):
    cfg = world.grid.config
    extent = (0.0, cfg.size_x_m, 0.0, cfg.size_y_m)
    snr = np.ma.masked_invalid(radio_map.snr_db[:, :, layer_k].T)
    cmap = plt.get_cmap("viridis").with_extremes(bad=SOLID_GREY)
    image = ax.imshow(snr, origin="lower", extent=extent, cmap=cmap, vmin=vmin, vmax=vmax,
                      interpolation="nearest")
    outage = (radio_map.outage_mask() & ~world.occupied)[:, :, layer_k].T
    ax.imshow(np.ma.masked_where(~outage, outage), origin="lower", extent=extent,
              cmap=ListedColormap([OUTAGE_COLOUR]), interpolation="nearest")
    _mark_sites(ax, world)
    free_in_layer = int(np.count_nonzero(~world.occupied[:, :, layer_k]))
    layer_share = float(outage.sum()) / free_in_layer if free_in_layer else 0.0
    share = radio_map.outage_share(flyable)
    band = f"{radio_map.config.f_mhz:g} MHz" + (" (scenario band)" if is_scenario_band else "")
    altitude_m = (layer_k + 0.5) * world.grid.cell_size_m
    ax.set_title(f"{band}\noutage: {share:.1%} of flyable cells, {layer_share:.1%} at {altitude_m:g} m",
                 fontsize=10)
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_aspect("equal")
    return image

"""Drawing for the study: functions that take axes and return their artists for live updates."""

# figure: new_figure, verdict text, stale artists; planes: root loci (Figs. 6, 7) and pole maps;
# time_response: simulation runs (Figs. 8-15); design: the step of Gp(s) and the plant's modes.

from .design import (
    ModeArtists,
    StepArtists,
    plot_mode_frequencies,
    plot_step_response,
    update_mode_marker,
    update_step_response,
)
from .figure import (
    STALE_ALPHA,
    VERDICT_COLORS,
    add_verdict,
    new_figure,
    set_stale,
    update_verdict,
)
from .planes import (
    PoleMapArtists,
    RootLocusArtists,
    plot_pole_map,
    plot_root_locus,
    plot_root_locus_grid,
    plot_root_locus_zoom,
    root_locus_limits,
    root_locus_zoom_extent,
    update_pole_map,
    update_root_locus,
    update_root_locus_marker,
)
from .time_response import (
    ComparedArtists,
    NearBarrierArtists,
    TimeResponseArtists,
    plot_compared_responses,
    plot_near_barrier,
    plot_run,
    plot_time_response,
    update_near_barrier,
    update_time_response,
)

__all__ = [
    "new_figure",
    "RootLocusArtists",
    "plot_root_locus",
    "plot_root_locus_zoom",
    "plot_root_locus_grid",
    "update_root_locus",
    "update_root_locus_marker",
    "root_locus_limits",
    "root_locus_zoom_extent",
    "TimeResponseArtists",
    "plot_time_response",
    "update_time_response",
    "NearBarrierArtists",
    "plot_near_barrier",
    "update_near_barrier",
    "ComparedArtists",
    "plot_compared_responses",
    "plot_run",
    "StepArtists",
    "plot_step_response",
    "update_step_response",
    "ModeArtists",
    "plot_mode_frequencies",
    "update_mode_marker",
    "PoleMapArtists",
    "plot_pole_map",
    "update_pole_map",
    "add_verdict",
    "update_verdict",
    "set_stale",
    "VERDICT_COLORS",
    "STALE_ALPHA",
]

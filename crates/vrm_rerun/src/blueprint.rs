//! The viewer layout, sent from Rust with `rerun::blueprint`.
//!
//! ```text
//! ┌────────┬─────────┬────────┬─────────┐
//! │ cam 1  │ cam 1   │ cam 2  │ cam 2   │   working resolution with the masks | source image
//! │ masks  │ source  │ masks  │ source  │   (on `frame`; the source column when sources are logged)
//! ├────────┴─────────┼────────┴─────────┤
//! │ path: cam 1      │ path: cam 2      │   (with a path) the path's images, on `path_step`
//! ├──────────────────┴──────┬───────────┤
//! │ manifold (3-D)          │ scree     │   roadmap/nodes, edges, trajectory, path, cursors
//! │                         ├───────────┤   (live: the time series of `live/` instead of the scree)
//! │                         │ roadmap | build | plan | ik | graph (tabs)
//! └─────────────────────────┴───────────┘
//! ```

use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    BarChartView, Blueprint, BlueprintPanel, ContainerLike, GraphView, Horizontal, Spatial2DView, Spatial3DView, Tabs,
    TextDocumentView, TimePanel, TimeSeriesView, Vertical,
};

use crate::paths;

/// What the layout has room for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LayoutOptions {
    /// A row for the path's image sequences (commands that plan).
    pub with_path: bool,
    /// A source-image view beside each camera (the recording's frames are logged).
    pub with_sources: bool,
    /// The live service: the `live/` time series, the `stats/live` tab, and the time panel on
    /// the wall clock.
    pub live: bool,
}

/// The layout for cameras whose entity-path parts are `cameras` (see
/// [`paths::camera_parts`]).
#[must_use]
pub fn layout(cameras: &[String], options: LayoutOptions) -> Blueprint {
    let camera_row: Vec<ContainerLike> = cameras
        .iter()
        .flat_map(|c| {
            let masks: ContainerLike =
                Spatial2DView::new(format!("{c} (working size, masks)")).with_origin(paths::camera(c)).into();
            let source: Option<ContainerLike> = options
                .with_sources
                .then(|| Spatial2DView::new(format!("{c} (source)")).with_origin(paths::source_image(c)).into());
            std::iter::once(masks).chain(source)
        })
        .collect();
    let mut rows: Vec<ContainerLike> = vec![Horizontal::new(camera_row).with_name("cameras").into()];
    let mut shares = vec![1.0f32];
    if options.with_path {
        let path_row: Vec<ContainerLike> = cameras
            .iter()
            .map(|c| Spatial2DView::new(format!("path: {c}")).with_origin(paths::path_camera(c)).into())
            .collect();
        rows.push(Horizontal::new(path_row).with_name("path images").into());
        shares.push(1.0);
    }
    let manifold = Spatial3DView::new("manifold").with_origin(paths::ROADMAP).with_contents([
        format!("+ {}", paths::ROADMAP_NODES),
        format!("+ {}", paths::ROADMAP_EDGES),
        format!("+ {}", paths::ROADMAP_TRAJECTORY),
        format!("+ {}", paths::ROADMAP_PATH),
        format!("+ {}", paths::ROADMAP_PATH_CURSOR),
        format!("+ {}", paths::ROADMAP_NODE_CURSOR),
        format!("+ {}", paths::ROADMAP_INSERTED),
        format!("+ {}", paths::ROADMAP_LOCATED),
    ]);
    let scree = BarChartView::new("scree (estimated DOF in orange)").with_origin(paths::DIMENSION);
    let mut tabs: Vec<ContainerLike> = Vec::new();
    if options.live {
        tabs.push(TextDocumentView::new("live").with_origin(paths::STATS_LIVE).into());
    }
    tabs.extend([
        TextDocumentView::new("roadmap").with_origin(paths::ROADMAP_INFO).into(),
        TextDocumentView::new("build").with_origin(paths::STATS_BUILD).into(),
        TextDocumentView::new("plan").with_origin(paths::STATS_PLAN).into(),
        TextDocumentView::new("ik").with_origin(paths::STATS_IK).into(),
        GraphView::new("graph").with_origin(paths::ROADMAP_GRAPH).into(),
    ]);
    let top: ContainerLike =
        if options.live { TimeSeriesView::new("live service").with_origin(paths::LIVE).into() } else { scree.into() };
    let side = Vertical::new([top, Tabs::new(tabs).into()]);
    rows.push(Horizontal::new([manifold.into(), side.into()]).with_column_shares([2.0, 1.0]).into());
    shares.push(2.0);
    let timeline = if options.live {
        paths::WALL_TIME
    } else if options.with_path {
        paths::PATH_STEP
    } else {
        paths::FRAME
    };
    // The views get most of the window: the blueprint panel starts collapsed, the time panel
    // as its play bar; the selection panel stays, as it lists a clicked node's details (id,
    // time, joints). The live service follows the newest data.
    let time = TimePanel::new().with_timeline(timeline).with_state(PanelState::Collapsed);
    let time = if options.live { time.with_play_state(PlayState::Following) } else { time };
    Blueprint::new(Vertical::new(rows).with_row_shares(shares))
        .with_auto_views(false)
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_time_panel(time)
}

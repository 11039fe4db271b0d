//! The viewer layout, sent from Rust with `rerun::blueprint`.
//!
//! ```text
//! ┌──────────────┬──────────────┬─────┐
//! │ camera 1     │ camera 2     │ ... │   image + foreground + obstacle masks, on `frame`
//! ├──────────────┼──────────────┼─────┤
//! │ path: cam 1  │ path: cam 2  │ ... │   (with a path) the path's images, on `path_step`
//! ├──────────────┴────────┬─────┴─────┤
//! │ manifold (3-D)        │ scree     │   roadmap/nodes, edges, path
//! │                       ├───────────┤
//! │                       │ roadmap | build | plan | graph (tabs)
//! └───────────────────────┴───────────┘
//! ```

use rerun::blueprint::{
    BarChartView, Blueprint, ContainerLike, GraphView, Horizontal, Spatial2DView, Spatial3DView, Tabs,
    TextDocumentView, TimePanel, Vertical,
};

use crate::paths;

/// The layout for cameras whose entity-path parts are `cameras` (see
/// [`paths::camera_parts`]); `with_path` adds the row of path image sequences.
#[must_use]
pub fn layout(cameras: &[String], with_path: bool) -> Blueprint {
    let camera_row: Vec<ContainerLike> =
        cameras.iter().map(|c| Spatial2DView::new(c.as_str()).with_origin(paths::camera(c)).into()).collect();
    let mut rows: Vec<ContainerLike> = vec![Horizontal::new(camera_row).with_name("cameras").into()];
    let mut shares = vec![1.0f32];
    if with_path {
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
        format!("+ {}", paths::ROADMAP_LOCATED),
    ]);
    let scree = BarChartView::new("scree (estimated DOF in orange)").with_origin(paths::DIMENSION);
    let docs = Tabs::new([
        TextDocumentView::new("roadmap").with_origin(paths::ROADMAP_INFO).into(),
        TextDocumentView::new("build").with_origin(paths::STATS_BUILD).into(),
        TextDocumentView::new("plan").with_origin(paths::STATS_PLAN).into(),
        TextDocumentView::new("ik").with_origin(paths::STATS_IK).into(),
        GraphView::new("graph").with_origin(paths::ROADMAP_GRAPH).into(),
    ]);
    let side = Vertical::new([scree.into(), docs.into()]);
    rows.push(Horizontal::new([manifold.into(), side.into()]).with_column_shares([2.0, 1.0]).into());
    shares.push(2.0);
    Blueprint::new(Vertical::new(rows).with_row_shares(shares))
        .with_auto_views(false)
        .with_time_panel(TimePanel::new().with_timeline(if with_path { paths::PATH_STEP } else { paths::FRAME }))
}

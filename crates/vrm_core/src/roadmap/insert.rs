//! Growing a roadmap without rebuilding it: the new frame sets' features and k-NN lists,
//! prepared beside the roadmap ([`Roadmap::prepare_insert`], which only reads it) and
//! appended ([`Roadmap::apply_insert`]).

use super::build::{same_views, BuildError, RoadmapBuilder};
use super::model::{Node, TrackedStore, ViewStore};
use crate::features::{FeatureForm, FeatureMatrix, StFeatures, VectorDistance};
use crate::knn::{row_norms, ExactOptions, GraphInsertion, KnnGraph, IN_PLACE_INSERT_MAX};
use crate::preprocess::ProcessedFrameSet;
use crate::roadmap::{Roadmap, GRAPH_SEARCH_BEAM};

impl Roadmap {
    /// Adds frame sets to the roadmap without rebuilding it (the live service grows its
    /// roadmap this way): their features are extracted as [`RoadmapBuilder`] does, their
    /// k-NN lists are computed against every node, existing lists are updated where a new
    /// node enters them, and the adjacency is re-symmetrised. For the exact metrics
    /// (`img-l2`, `rp-l2`, `itp-l2`, `joint`, and `st-hausdorff` built with 0 candidates)
    /// the result equals a rebuild on all frame sets. The dimension estimate is kept.
    ///
    /// The same as [`prepare_insert`](Self::prepare_insert) then
    /// [`apply_insert`](Self::apply_insert).
    pub fn insert(&mut self, frames: &[ProcessedFrameSet]) -> Result<(), BuildError> {
        let prepared = self.prepare_insert(frames)?;
        self.apply_insert(prepared)
    }

    /// Everything [`insert`](Self::insert) computes, made beside the roadmap (which is
    /// only read, so it keeps answering meanwhile): the new nodes' stores and features
    /// and the graph's growth.
    ///
    /// For the vector metrics (`rp-l2`, `itp-l2`, `joint`) and batches of at most
    /// [`IN_PLACE_INSERT_MAX`] frame sets, the growth is an edit of the graph
    /// ([`GraphInsertion`]) and nothing of the roadmap's size is allocated. For an exact
    /// graph it costs `b·n` distances for `b` frame sets, each old feature row read once
    /// (the first insertion into an L2 graph also computes every row's norm, kept for the
    /// next ones), and equals a rebuild. For an approximate (`--approximate`) L2 graph the
    /// new rows' neighbours are found by searching the graph
    /// ([`KnnGraph::insertion_l2_by_search`], beam [`GRAPH_SEARCH_BEAM`]): about
    /// `b·(4√n + beam·degree)` distances. Larger batches merge into a copy of the graph.
    /// `st-hausdorff` recomputes its embedding of all nodes and `img-l2` its image vectors
    /// of all nodes.
    pub fn prepare_insert(&self, frames: &[ProcessedFrameSet]) -> Result<PreparedInsertion, BuildError> {
        let base_len = self.len();
        let Some(first) = frames.first() else {
            return Ok(PreparedInsertion {
                base_len,
                nodes: Vec::new(),
                views: Vec::new(),
                tracked: Vec::new(),
                has_tracked: self.tracked.is_some(),
                rows: Vec::new(),
                st: None,
                features: None,
                norms: NormUpdate::Keep,
                graph: None,
            });
        };
        let mut fresh = RoadmapBuilder::new(self.build_options(), self.params.preprocess.clone())?;
        fresh.features.projection = self.cached_projection(true)?;
        fresh.push(frames)?;
        let bad = |what: String| BuildError::Frame { time_ns: first.time_ns, what };
        if !same_views(fresh.cameras.as_deref(), &self.params.cameras) {
            return Err(bad("the frame sets' cameras or sizes differ from the roadmap's".into()));
        }
        if fresh.joint_names.clone().unwrap_or_default() != self.joint_names {
            return Err(bad("the frame sets' joints differ from the roadmap's".into()));
        }
        let sizes_ok = fresh.views.len() == self.views.len()
            && fresh.views.iter().zip(&self.views).all(|(a, b)| (a.width(), a.height()) == (b.width(), b.height()));
        if !sizes_ok {
            return Err(bad("view sizes differ from the roadmap's".into()));
        }
        let form = self.metric().form();
        let vectors = matches!(form, FeatureForm::Vectors(_));
        if vectors && fresh.features.dim != self.features.dim {
            return Err(bad(format!(
                "{} feature dimensions, the roadmap has {}",
                fresh.features.dim, self.features.dim
            )));
        }
        let nodes = std::mem::take(&mut fresh.nodes);
        let views = std::mem::take(&mut fresh.views);
        let tracked = std::mem::take(&mut fresh.tracked);
        let has_tracked = fresh.has_tracked == Some(true);
        let count = nodes.len();
        let n_new = base_len + count;
        let rows = FeatureMatrix::new(
            if vectors { count } else { 0 },
            fresh.features.dim,
            std::mem::take(&mut fresh.features.rows),
        )?;
        let mut st_all = None;
        let mut features = None;
        let in_place = count <= IN_PLACE_INSERT_MAX;
        let mut norms = NormUpdate::Drop;
        let graph = match form {
            FeatureForm::Vectors(VectorDistance::L2) if in_place && self.params.approximate => {
                let options = ExactOptions::default();
                Growth::InPlace(self.graph.insertion_l2_by_search(
                    &self.features,
                    &rows,
                    GRAPH_SEARCH_BEAM,
                    &options,
                )?)
            }
            FeatureForm::Vectors(VectorDistance::L2) if in_place => {
                let options = ExactOptions::default();
                let fresh_norms = match &self.norms.0 {
                    Some(cached) if cached.len() == base_len => None,
                    _ => Some(row_norms(&self.features, &options)?),
                };
                let old = fresh_norms.as_deref().or(self.norms.0.as_deref()).unwrap_or_default();
                let growth = self.graph.insertion_l2(&self.features, old, &rows, &options)?;
                let new_norms = row_norms(&rows, &options)?;
                norms = match fresh_norms {
                    Some(mut all) => {
                        all.extend(new_norms);
                        NormUpdate::Replace(all)
                    }
                    None => NormUpdate::Extend(new_norms),
                };
                Growth::InPlace(growth)
            }
            FeatureForm::Vectors(VectorDistance::L2) => {
                Growth::Whole(self.graph.inserted_l2(&self.features, &rows, &ExactOptions::default())?)
            }
            FeatureForm::Foregrounds => {
                // The vectors are the stored foregrounds, exactly as the build made them.
                let mut all_views = self.views.clone();
                for (store, new) in all_views.iter_mut().zip(&views) {
                    store.append(new).ok_or_else(|| bad("view sizes differ from the roadmap's".into()))?;
                }
                let mut all_nodes = self.nodes.clone();
                all_nodes.extend(nodes.iter().cloned());
                fresh.views = all_views;
                fresh.nodes = all_nodes;
                let x = fresh.image_features()?;
                let mut graph = self.graph.clone();
                graph.insert_l2(&x, &ExactOptions::default())?;
                Growth::Whole(graph)
            }
            FeatureForm::Vectors(VectorDistance::Other(d)) => {
                let x = &self.features;
                let row = |i: usize| if i < base_len { x.row(i) } else { rows.row(i - base_len) };
                let dist = |i: usize, j: usize| d(row(i), row(j));
                if in_place {
                    Growth::InPlace(self.graph.insertion_with(n_new, dist)?)
                } else {
                    let mut graph = self.graph.clone();
                    graph.insert_with(n_new, dist)?;
                    Growth::Whole(graph)
                }
            }
            FeatureForm::PointSets(sets) => {
                let mut st = self.st.clone().unwrap_or_default();
                st.extend(std::mem::take(&mut fresh.features.point_sets));
                let growth = self.graph.insertion_with(n_new, |i, j| (sets.distance)(&st[i], &st[j]))?;
                features = Some((sets.embedding)(&st)?);
                st_all = Some(st);
                Growth::InPlace(growth)
            }
        };
        Ok(PreparedInsertion {
            base_len,
            nodes,
            views,
            tracked,
            has_tracked,
            rows: rows.data.into_vec(),
            st: st_all,
            features,
            norms,
            graph: Some(graph),
        })
    }

    /// Appends what [`prepare_insert`](Self::prepare_insert) made from this roadmap: the
    /// new nodes, their stores and feature rows (amortised `O(batch)`), and swaps in the
    /// grown graph. An error (the roadmap changed since, or the stores do not fit) leaves
    /// the roadmap unchanged.
    pub fn apply_insert(&mut self, prepared: PreparedInsertion) -> Result<(), BuildError> {
        let PreparedInsertion { base_len, nodes, views, tracked, has_tracked, rows, st, features, norms, graph } =
            prepared;
        let Some(graph) = graph else {
            return Ok(());
        };
        let changed = |what: String| BuildError::Invalid(format!("the prepared insertion does not fit: {what}"));
        if self.len() != base_len || self.graph.len() != base_len {
            return Err(changed(format!("it was made for {base_len} nodes, the roadmap has {}", self.len())));
        }
        let graph_nodes = match &graph {
            Growth::InPlace(g) => (g.first_node() == base_len).then_some(g.nodes()),
            Growth::Whole(g) => Some(g.len()),
        };
        if graph_nodes != Some(base_len + nodes.len()) {
            return Err(changed(format!("a graph of {graph_nodes:?} nodes for {} nodes", base_len + nodes.len())));
        }
        let fits = views.len() == self.views.len()
            && views.iter().zip(&self.views).all(|(a, b)| (a.width(), a.height()) == (b.width(), b.height()))
            && views.iter().all(|v| v.len() == nodes.len());
        if !fits {
            return Err(changed("view stores of other sizes or counts".into()));
        }
        let vectors = matches!(self.metric().form(), FeatureForm::Vectors(_));
        if vectors && rows.len() != nodes.len() * self.features.dim {
            return Err(changed(format!("{} feature values for {} nodes", rows.len(), nodes.len())));
        }
        // Checked: nothing below fails.
        match graph {
            Growth::InPlace(growth) => self.graph.apply_insertion(growth).map_err(|e| changed(e.to_string()))?,
            Growth::Whole(grown) => self.graph = grown,
        }
        for (store, new) in self.views.iter_mut().zip(&views) {
            store.append(new).ok_or_else(|| changed("view sizes".into()))?;
        }
        let tracked_ok = self.tracked.is_some() == has_tracked;
        if let Some(stores) = &mut self.tracked {
            for (store, new) in stores.iter_mut().zip(&tracked) {
                store.append(new);
            }
        }
        if !tracked_ok {
            // Tracked points only for some nodes would misalign the stores: drop them.
            self.tracked = None;
        }
        self.nodes.extend(nodes);
        if vectors {
            self.features.data.to_mut().extend_from_slice(&rows);
            self.features.n += rows.len().checked_div(self.features.dim).unwrap_or(0);
        }
        if let Some(st) = st {
            self.st = Some(st);
        }
        if let Some(features) = features {
            self.features = features;
        }
        match norms {
            NormUpdate::Keep => {}
            NormUpdate::Drop => self.norms.0 = None,
            NormUpdate::Replace(all) => self.norms.0 = Some(all),
            NormUpdate::Extend(new) => {
                if let Some(cached) = &mut self.norms.0 {
                    cached.extend(new);
                }
            }
        }
        Ok(())
    }
}

/// An insertion computed beside a roadmap by [`Roadmap::prepare_insert`], to be appended by
/// [`Roadmap::apply_insert`] to the same roadmap.
#[derive(Debug)]
pub struct PreparedInsertion {
    base_len: usize,
    nodes: Vec<Node>,
    views: Vec<ViewStore>,
    tracked: Vec<TrackedStore>,
    has_tracked: bool,
    /// The new nodes' feature rows (vector metrics).
    rows: Vec<f32>,
    /// `st-hausdorff`: the point sets of all nodes.
    st: Option<Vec<StFeatures>>,
    /// `st-hausdorff`: the embedding of all nodes.
    features: Option<FeatureMatrix>,
    /// What becomes of the cached feature norms.
    norms: NormUpdate,
    /// The graph's growth (`None`: nothing to insert).
    graph: Option<Growth>,
}

/// How a prepared insertion grows the graph.
#[derive(Debug)]
enum Growth {
    /// An edit written into the graph.
    InPlace(GraphInsertion),
    /// The whole grown graph, swapped in.
    Whole(KnnGraph),
}

/// What an insertion does to [`Roadmap`]'s cached feature norms.
#[derive(Debug)]
enum NormUpdate {
    /// Nothing (nothing inserted).
    Keep,
    /// They no longer describe the features.
    Drop,
    /// Every node's, computed for this insertion.
    Replace(Vec<f32>),
    /// The new nodes', after the cached ones.
    Extend(Vec<f32>),
}

impl PreparedInsertion {
    /// The first new node (the roadmap's size it was made for).
    #[must_use]
    pub fn first_node(&self) -> usize {
        self.base_len
    }

    /// New nodes.
    #[must_use]
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True when it adds nothing.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
}

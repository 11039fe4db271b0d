//! The service as ROS 2 nodes on rmw_zenoh see it (`ros.middleware = "rmw_zenoh"`): one node,
//! `vrm_<robot>`, announced by rmw_zenoh liveliness tokens with its subscriptions (cameras,
//! joint states, plan requests) and publishers (the path's JointTrajectory, plan responses),
//! so that `ros2 node list` / `ros2 topic list` show them and rmw_zenoh subscriptions match.
//!
//! The plan is offered as a topic pair of `std_msgs/msg/String` (the request's JSON on
//! `/vrm/<robot>/plan_request`, every answer on `/vrm/<robot>/plan_response`; behind
//! zenoh-bridge-ros2dds the same pair on the bridge's keys, declared by the service), not as a
//! ROS 2 service: a service needs a `.srv` type of vrm's, built into an interface package on every
//! machine that calls it, and its hash; the topic pair needs nothing a ROS 2 install lacks,
//! and a request's `id` comes back in its answer.

use std::sync::Arc;

use zenoh::key_expr::KeyExpr;
use zenoh::liveliness::LivelinessToken;
use zenoh::Session;

use crate::keys::{self, RosEntity, RosType, RMW_ZENOH_DEFAULT_QOS};
use crate::rmw::RosPublisher;
use crate::service::ServeError;

/// The node's liveliness tokens and its publishers.
pub(crate) struct RosNode {
    announcer: Announcer,
    /// The path's JointTrajectory.
    pub trajectory: Arc<RosPublisher>,
    /// Answers on the plan topic pair.
    pub plan_response: Arc<RosPublisher>,
}

/// Declares the node's entities, each with its liveliness token (ids from 1: the node is 0).
struct Announcer {
    domain: u32,
    zid: String,
    node: String,
    next_id: u32,
    tokens: Vec<LivelinessToken>,
}

fn zerr(what: String) -> impl FnOnce(zenoh::Error) -> ServeError {
    move |source| ServeError::Zenoh { what, source }
}

async fn token(session: &Session, key: KeyExpr<'static>) -> Result<LivelinessToken, ServeError> {
    session.liveliness().declare_token(key.clone()).await.map_err(zerr(format!("declaring the liveliness token {key}")))
}

impl Announcer {
    fn entity_key(&mut self, entity: RosEntity, topic: &str, ty: &RosType) -> Result<KeyExpr<'static>, ServeError> {
        let id = self.next_id;
        self.next_id += 1;
        let topic = Some((topic, ty, RMW_ZENOH_DEFAULT_QOS));
        Ok(keys::rmw_zenoh_liveliness_key(self.domain, &self.zid, 0, id, entity, &self.node, topic)?)
    }

    async fn publisher(&mut self, session: &Session, topic: &str, ty: &RosType) -> Result<RosPublisher, ServeError> {
        let liveliness = self.entity_key(RosEntity::Publisher, topic, ty)?;
        let key = keys::rmw_zenoh_topic_key(self.domain, topic, ty, false)?;
        let publisher =
            session.declare_publisher(key.clone()).await.map_err(zerr(format!("declaring the publisher on {key}")))?;
        self.tokens.push(token(session, liveliness.clone()).await?);
        Ok(RosPublisher::new(publisher, &liveliness))
    }
}

impl RosNode {
    /// Announces the node and declares its two publishers.
    pub(crate) async fn declare(session: &Session, domain: u32, service_keys: &keys::Keys) -> Result<Self, ServeError> {
        let node = service_keys.ros_node_name();
        let zid = session.zid().to_string();
        let node_key = keys::rmw_zenoh_liveliness_key(domain, &zid, 0, 0, RosEntity::Node, &node, None)?;
        let tokens = vec![token(session, node_key).await?];
        let mut announcer = Announcer { domain, zid, node, next_id: 1, tokens };
        let trajectory = announcer
            .publisher(session, &service_keys.ros_joint_trajectory_topic(), &keys::ros_types::JOINT_TRAJECTORY)
            .await?;
        let plan_response =
            announcer.publisher(session, &service_keys.ros_plan_response_topic(), &keys::ros_types::STRING).await?;
        Ok(Self { announcer, trajectory: Arc::new(trajectory), plan_response: Arc::new(plan_response) })
    }

    /// Announces a subscription of the node to `topic` (the subscriber itself is the
    /// caller's).
    pub(crate) async fn announce_subscription(
        &mut self,
        session: &Session,
        topic: &str,
        ty: &RosType,
    ) -> Result<(), ServeError> {
        let key = self.announcer.entity_key(RosEntity::Subscription, topic, ty)?;
        self.announcer.tokens.push(token(session, key).await?);
        Ok(())
    }

    /// The rmw_zenoh key of `topic` to subscribe to (any type hash).
    pub(crate) fn subscription_key(&self, topic: &str, ty: &RosType) -> Result<KeyExpr<'static>, ServeError> {
        Ok(keys::rmw_zenoh_topic_key(self.announcer.domain, topic, ty, true)?)
    }

    /// Undeclares the tokens: ROS 2 tools stop listing the node.
    pub(crate) async fn undeclare(self) -> Result<(), ServeError> {
        for t in self.announcer.tokens {
            t.undeclare().await.map_err(zerr("undeclaring a ROS 2 liveliness token".into()))?;
        }
        Ok(())
    }
}

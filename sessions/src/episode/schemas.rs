//! The protobuf messages of the episode file (the one copy in `sadp-schemas`) and the
//! FileDescriptorSets embedded as MCAP schemas, one self-contained set per schema.

pub(crate) use sadp_schemas::{
    FRAME_FDS, LOG_FDS, MESSAGE_ENCODING, POINT_CLOUD_FDS, POSE_IN_FRAME_FDS, RAW_IMAGE_FDS,
    SCHEMA_ENCODING, foxglove, sadp,
};

/// One channel of the episode file: topic, schema name and its FileDescriptorSet.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ChannelSpec {
    pub(crate) topic: &'static str,
    pub(crate) schema: &'static str,
    pub(crate) descriptor_set: &'static [u8],
}

pub(crate) const FRAME: ChannelSpec = ChannelSpec {
    topic: super::TOPIC_FRAME,
    schema: "sadp.Frame",
    descriptor_set: FRAME_FDS,
};
pub(crate) const TARGET_POINTS: ChannelSpec = ChannelSpec {
    topic: super::TOPIC_TARGET_POINTS,
    schema: "foxglove.PointCloud",
    descriptor_set: POINT_CLOUD_FDS,
};
pub(crate) const TCP: ChannelSpec = ChannelSpec {
    topic: super::TOPIC_TCP,
    schema: "foxglove.PoseInFrame",
    descriptor_set: POSE_IN_FRAME_FDS,
};
pub(crate) const RGB: ChannelSpec = ChannelSpec {
    topic: super::TOPIC_RGB,
    schema: "foxglove.RawImage",
    descriptor_set: RAW_IMAGE_FDS,
};
pub(crate) const EVENTS: ChannelSpec = ChannelSpec {
    topic: super::TOPIC_EVENTS,
    schema: "foxglove.Log",
    descriptor_set: LOG_FDS,
};

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message;

    #[test]
    fn each_descriptor_set_holds_its_message_and_imports() {
        for spec in [FRAME, TARGET_POINTS, TCP, RGB, EVENTS] {
            let fds = prost_types::FileDescriptorSet::decode(spec.descriptor_set).unwrap();
            let (pkg, msg) = spec.schema.split_once('.').unwrap();
            let has = fds
                .file
                .iter()
                .any(|f| f.package() == pkg && f.message_type.iter().any(|m| m.name() == msg));
            assert!(has, "{} missing from its descriptor set", spec.schema);
            let names: Vec<&str> = fds.file.iter().map(|f| f.name()).collect();
            for f in &fds.file {
                for dep in &f.dependency {
                    assert!(
                        names.contains(&dep.as_str()),
                        "{}: {dep} not embedded",
                        spec.schema
                    );
                }
            }
        }
        let pc = prost_types::FileDescriptorSet::decode(POINT_CLOUD_FDS).unwrap();
        let names: Vec<&str> = pc.file.iter().map(|f| f.name()).collect();
        for dep in [
            "google/protobuf/timestamp.proto",
            "foxglove/Pose.proto",
            "foxglove/Vector3.proto",
            "foxglove/Quaternion.proto",
            "foxglove/PackedElementField.proto",
        ] {
            assert!(names.contains(&dep), "{dep} not in {names:?}");
        }
    }
}

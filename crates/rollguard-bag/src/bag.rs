//! MCAP bags with the `ros2` profile, as rosbag2 writes them.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use crate::msgs::MessageType;

/// Why a bag could not be written.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// The file could not be created or written.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: String,
        /// The error.
        source: std::io::Error,
    },
    /// The MCAP layer failed.
    #[error("{path}: MCAP: {source}")]
    Mcap {
        /// The path.
        path: String,
        /// The error.
        source: mcap::McapError,
    },
    /// A message for a topic that was never added.
    #[error("{path}: no channel for topic `{topic}`")]
    UnknownTopic {
        /// The path.
        path: String,
        /// The topic.
        topic: String,
    },
}

/// A bag being written.
pub struct BagWriter {
    writer: mcap::Writer<BufWriter<File>>,
    channels: HashMap<String, (u16, u32)>,
    schemas: HashMap<String, u16>,
    path: String,
}

impl BagWriter {
    /// Creates the file.
    pub fn create(path: &Path) -> Result<Self, BagError> {
        let p = path.display().to_string();
        let file = File::create(path).map_err(|source| BagError::Io {
            path: p.clone(),
            source,
        })?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .compression(None)
            .create(BufWriter::new(file))
            .map_err(|source| BagError::Mcap {
                path: p.clone(),
                source,
            })?;
        Ok(Self {
            writer,
            channels: HashMap::new(),
            schemas: HashMap::new(),
            path: p,
        })
    }

    /// Adds a topic of the given type (CDR encoded).
    pub fn add_topic(&mut self, topic: &str, ty: &MessageType) -> Result<(), BagError> {
        self.add_topic_with_schema(topic, ty.name, &ty.definition)
    }

    /// Adds a topic whose type is known only by name and `ros2msg`
    /// definition (as read from another bag).
    pub fn add_topic_with_schema(
        &mut self,
        topic: &str,
        type_name: &str,
        definition: &str,
    ) -> Result<(), BagError> {
        let schema = match self.schemas.get(type_name) {
            Some(id) => *id,
            None => {
                let id = self
                    .writer
                    .add_schema(type_name, "ros2msg", definition.as_bytes())
                    .map_err(|source| BagError::Mcap {
                        path: self.path.clone(),
                        source,
                    })?;
                self.schemas.insert(type_name.to_string(), id);
                id
            }
        };
        let ch = self
            .writer
            .add_channel(schema, topic, "cdr", &BTreeMap::new())
            .map_err(|source| BagError::Mcap {
                path: self.path.clone(),
                source,
            })?;
        self.channels.insert(topic.to_string(), (ch, 0));
        Ok(())
    }

    /// Writes one serialised message at `t_s` (log and publish time).
    pub fn write(&mut self, topic: &str, t_s: f64, data: &[u8]) -> Result<(), BagError> {
        self.write_ns(topic, (t_s.max(0.0) * 1e9).round() as u64, data)
    }

    /// Writes one serialised message at `ns` (log and publish time).
    pub fn write_ns(&mut self, topic: &str, ns: u64, data: &[u8]) -> Result<(), BagError> {
        let (id, seq) = self
            .channels
            .get_mut(topic)
            .ok_or_else(|| BagError::UnknownTopic {
                path: self.path.clone(),
                topic: topic.to_string(),
            })?;
        *seq += 1;
        let header = mcap::records::MessageHeader {
            channel_id: *id,
            sequence: *seq,
            log_time: ns,
            publish_time: ns,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|source| BagError::Mcap {
                path: self.path.clone(),
                source,
            })
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<(), BagError> {
        self.writer.finish().map_err(|source| BagError::Mcap {
            path: self.path.clone(),
            source,
        })?;
        Ok(())
    }
}

/// One message read from a bag.
#[derive(Debug, Clone, PartialEq)]
pub struct BagMessage {
    /// Topic.
    pub topic: String,
    /// Schema name, e.g. `geometry_msgs/msg/TwistStamped`.
    pub type_name: String,
    /// Log time, ns.
    pub log_time_ns: u64,
    /// Serialised payload (CDR).
    pub data: Vec<u8>,
}

/// A topic of a bag and its type.
#[derive(Debug, Clone, PartialEq)]
pub struct BagTopic {
    /// Topic.
    pub topic: String,
    /// Schema name, e.g. `geometry_msgs/msg/TwistStamped`.
    pub type_name: String,
    /// The schema's definition (`ros2msg` text), as stored.
    pub definition: String,
}

/// Reads every message of an MCAP file, in file order.
pub fn read_bag(path: &Path) -> Result<Vec<BagMessage>, BagError> {
    read_bag_with_topics(path).map(|(m, _)| m)
}

/// Reads every message of an MCAP file, in file order, and the topics in
/// the order they first appear.
pub fn read_bag_with_topics(path: &Path) -> Result<(Vec<BagMessage>, Vec<BagTopic>), BagError> {
    let p = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| BagError::Io {
        path: p.clone(),
        source,
    })?;
    let stream = mcap::MessageStream::new(&bytes).map_err(|source| BagError::Mcap {
        path: p.clone(),
        source,
    })?;
    let mut out = Vec::new();
    let mut topics: Vec<BagTopic> = Vec::new();
    for m in stream {
        let m = m.map_err(|source| BagError::Mcap {
            path: p.clone(),
            source,
        })?;
        let type_name = m
            .channel
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        if !topics.iter().any(|t| t.topic == m.channel.topic) {
            topics.push(BagTopic {
                topic: m.channel.topic.clone(),
                type_name: type_name.clone(),
                definition: m
                    .channel
                    .schema
                    .as_ref()
                    .map(|s| String::from_utf8_lossy(&s.data).into_owned())
                    .unwrap_or_default(),
            });
        }
        out.push(BagMessage {
            topic: m.channel.topic.clone(),
            type_name,
            log_time_ns: m.log_time,
            data: m.data.into_owned(),
        });
    }
    Ok((out, topics))
}

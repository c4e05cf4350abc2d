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
    /// The file is not an MCAP file (its first bytes are not the MCAP magic).
    #[error("{path}: not an MCAP bag: it starts with {found} where an MCAP file starts with 89 4D 43 41 50 30 0D 0A (\"\\x89MCAP0\\r\\n\"); a rosbag2 SQLite bag (.db3) converts with `ros2 bag convert`")]
    NotMcap {
        /// The path.
        path: String,
        /// The first bytes found, in hex.
        found: String,
    },
    /// The bag could not be read; `hint` says what to do about it.
    #[error("{path}: MCAP: {source}{hint}")]
    Read {
        /// The path.
        path: String,
        /// The error.
        source: mcap::McapError,
        /// How to repair or convert the bag, if that can help (may be empty).
        hint: &'static str,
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

    /// Writes a metadata record (MCAP `Metadata`: a name and string pairs;
    /// `mcap info` and Foxglove show it): how the bag was made.
    pub fn write_metadata(
        &mut self,
        name: &str,
        entries: &BTreeMap<String, String>,
    ) -> Result<(), BagError> {
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: name.to_string(),
                metadata: entries.clone(),
            })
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

/// A bag's metadata record: its name and string pairs.
pub type BagMetadata = (String, BTreeMap<String, String>);

/// At most this many metadata records are kept from a bag.
pub const MAX_METADATA_RECORDS: usize = 64;

/// Everything rollguard reads from a bag.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BagContents {
    /// Every message, in file order.
    pub messages: Vec<BagMessage>,
    /// The topics in the order they first appear.
    pub topics: Vec<BagTopic>,
    /// The metadata records (at most [`MAX_METADATA_RECORDS`]), in file
    /// order.
    pub metadata: Vec<BagMetadata>,
}

/// The largest record, and the largest chunk (compressed or decompressed),
/// a bag may hold, bytes: 64 MiB. Common writers chunk at 768 KiB
/// (rosbag2's MCAP plugin) to 4 MiB, and a raw 4K camera frame is 25 MB,
/// so this refuses only a corrupt length field, before anything that large
/// is allocated.
pub const MAX_RECORD_BYTES: usize = 64 << 20;

/// True when `bytes` start with the MCAP magic (what a bag is recognised
/// by, whatever its file name says).
pub fn is_mcap(bytes: &[u8]) -> bool {
    bytes.starts_with(mcap::MAGIC)
}

/// True when the file at `path` starts with the MCAP magic. Reads only
/// those 8 bytes; an unreadable or shorter file is not a bag (its reader
/// then reports why it cannot be read).
pub fn is_mcap_file(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 8];
    File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && is_mcap(&head)
}

/// Reads every message of an MCAP file, in file order.
pub fn read_bag(path: &Path) -> Result<Vec<BagMessage>, BagError> {
    read_bag_with_topics(path).map(|(m, _)| m)
}

/// Reads every message of an MCAP file, in file order, and the topics in
/// the order they first appear. Chunks may be uncompressed, zstd or lz4
/// (decoded in pure Rust).
pub fn read_bag_with_topics(path: &Path) -> Result<(Vec<BagMessage>, Vec<BagTopic>), BagError> {
    read_bag_contents(path).map(|c| (c.messages, c.topics))
}

/// Messages, topics and metadata of an MCAP file.
pub fn read_bag_contents(path: &Path) -> Result<BagContents, BagError> {
    let p = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| BagError::Io {
        path: p.clone(),
        source,
    })?;
    read_bag_contents_bytes(&p, &bytes)
}

/// [`read_bag_with_topics`] on a bag already in memory; `name` names it in
/// errors. Allocation is bounded by the input: a record is buffered only as
/// far as the input holds it, and a decompressed chunk is limited to
/// [`MAX_RECORD_BYTES`].
pub fn read_bag_bytes(
    name: &str,
    bytes: &[u8],
) -> Result<(Vec<BagMessage>, Vec<BagTopic>), BagError> {
    read_bag_contents_bytes(name, bytes).map(|c| (c.messages, c.topics))
}

/// [`read_bag_contents`] on a bag already in memory, bounded as
/// [`read_bag_bytes`] is.
pub fn read_bag_contents_bytes(name: &str, bytes: &[u8]) -> Result<BagContents, BagError> {
    if !is_mcap(bytes) {
        let found = bytes
            .iter()
            .take(8)
            .map(|b| format!("{b:02X}"))
            .collect::<Vec<_>>()
            .join(" ");
        return Err(BagError::NotMcap {
            path: name.to_string(),
            found: if found.is_empty() {
                "nothing (an empty file)".to_string()
            } else {
                found
            },
        });
    }
    let read_err = |source: mcap::McapError| {
        let hint = match &source {
            mcap::McapError::UnexpectedEof
            | mcap::McapError::UnexpectedEoc
            | mcap::McapError::BadMagic
            | mcap::McapError::BadChunkCrc { .. }
            | mcap::McapError::BadDataCrc { .. } => {
                " (a truncated or damaged bag, e.g. a recorder that did not finish: `mcap recover IN.mcap -o OUT.mcap` writes what is readable)"
            }
            mcap::McapError::UnsupportedCompression(_) => {
                " (rollguard reads uncompressed, zstd and lz4 chunks: `mcap convert IN.mcap OUT.mcap --compression zstd` rewrites it)"
            }
            _ => "",
        };
        BagError::Read {
            path: name.to_string(),
            source,
            hint,
        }
    };
    // Chunks come out whole and are decoded here (`emit_chunks`), not by
    // the mcap crate: its reader of uncompressed chunks overflows on an
    // inner record longer than the chunk (mcap 0.26.0 linear_reader.rs:745,
    // found by the mcap_bag fuzz target).
    let options = mcap::sans_io::LinearReaderOptions::default()
        .with_emit_chunks(true)
        .with_record_length_limit(MAX_RECORD_BYTES);
    let mut reader = mcap::sans_io::LinearReader::new_with_options(options);
    let mut links = Links::default();
    let mut rest = bytes;
    while let Some(event) = reader.next_event() {
        match event.map_err(read_err)? {
            mcap::sans_io::LinearReadEvent::ReadRequest(need) => {
                // Never more than the input still holds: a corrupt length
                // field cannot make this allocate beyond the file.
                let n = need.min(rest.len());
                let (now, later) = rest.split_at(n);
                reader.insert(n).copy_from_slice(now);
                reader.notify_read(n);
                rest = later;
            }
            mcap::sans_io::LinearReadEvent::Record { opcode, data } => {
                if links.past_data_end {
                    // The summary repeats schemas and channels; read on to
                    // the end magic only.
                    continue;
                }
                match parse_needed(opcode, data).map_err(read_err)? {
                    Some(mcap::records::Record::Chunk { header, data }) => {
                        let records =
                            crate::compression::decode_chunk(&header, &data).map_err(read_err)?;
                        for (opcode, body) in chunk_records(&records).map_err(read_err)? {
                            if let Some(inner) = parse_needed(opcode, body).map_err(read_err)? {
                                links.take(inner, true).map_err(read_err)?;
                            }
                        }
                    }
                    Some(record) => links.take(record, false).map_err(read_err)?,
                    None => {}
                }
            }
        }
    }
    Ok(BagContents {
        messages: links.messages,
        topics: links.topics,
        metadata: links.metadata,
    })
}

/// The records a bag's messages need (schemas, channels, messages, chunks,
/// the data end), parsed; every other record is skipped unparsed. (The
/// mcap crate's attachment parser slices past the end of a short record:
/// mcap 0.26.0 read.rs:176, found by the mcap_bag fuzz target.)
fn parse_needed(
    opcode: u8,
    body: &[u8],
) -> Result<Option<mcap::records::Record<'_>>, mcap::McapError> {
    use mcap::records::op;
    match opcode {
        op::SCHEMA | op::CHANNEL | op::MESSAGE | op::CHUNK | op::DATA_END | op::METADATA => {
            mcap::parse_record(opcode, body).map(Some)
        }
        _ => Ok(None),
    }
}

/// The records of a decoded chunk: (opcode, body), every length checked
/// against what the chunk holds.
fn chunk_records(mut rest: &[u8]) -> Result<Vec<(u8, &[u8])>, mcap::McapError> {
    let mut out = Vec::new();
    while !rest.is_empty() {
        let (head, body) = rest
            .split_at_checked(9)
            .ok_or(mcap::McapError::UnexpectedEoc)?;
        let mut len = [0u8; 8];
        len.copy_from_slice(&head[1..]);
        let len = usize::try_from(u64::from_le_bytes(len)).unwrap_or(usize::MAX);
        let (record, after) = body
            .split_at_checked(len)
            .ok_or(mcap::McapError::UnexpectedEoc)?;
        out.push((head[0], record));
        rest = after;
    }
    Ok(out)
}

/// Schemas and channels seen so far, and the messages linked to them.
#[derive(Default)]
struct Links {
    schemas: HashMap<u16, (String, Vec<u8>)>,
    channels: HashMap<u16, (String, u16)>,
    messages: Vec<BagMessage>,
    topics: Vec<BagTopic>,
    metadata: Vec<BagMetadata>,
    past_data_end: bool,
}

impl Links {
    fn take(
        &mut self,
        record: mcap::records::Record<'_>,
        in_chunk: bool,
    ) -> Result<(), mcap::McapError> {
        use mcap::records::Record;
        match record {
            Record::Metadata(m) if self.metadata.len() < MAX_METADATA_RECORDS => {
                self.metadata.push((m.name, m.metadata));
            }
            Record::Schema { header, data } => {
                if header.id == 0 {
                    return Err(mcap::McapError::InvalidSchemaId);
                }
                let new = (header.name, data.into_owned());
                if let Some(old) = self.schemas.get(&header.id) {
                    if *old != new {
                        return Err(mcap::McapError::ConflictingSchemas(new.0));
                    }
                } else {
                    self.schemas.insert(header.id, new);
                }
            }
            Record::Channel(c) => {
                if c.schema_id != 0 && !self.schemas.contains_key(&c.schema_id) {
                    return Err(mcap::McapError::UnknownSchema(c.topic, c.schema_id));
                }
                let new = (c.topic, c.schema_id);
                if let Some(old) = self.channels.get(&c.id) {
                    if *old != new {
                        return Err(mcap::McapError::ConflictingChannels(new.0));
                    }
                } else {
                    self.channels.insert(c.id, new);
                }
            }
            Record::Message { header, data } => {
                let (topic, schema_id) = self.channels.get(&header.channel_id).ok_or(
                    mcap::McapError::UnknownChannel(header.sequence, header.channel_id),
                )?;
                let (type_name, definition) = self
                    .schemas
                    .get(schema_id)
                    .map(|(n, d)| (n.clone(), d.as_slice()))
                    .unwrap_or_default();
                if !self.topics.iter().any(|t| t.topic == *topic) {
                    self.topics.push(BagTopic {
                        topic: topic.clone(),
                        type_name: type_name.clone(),
                        definition: String::from_utf8_lossy(definition).into_owned(),
                    });
                }
                self.messages.push(BagMessage {
                    topic: topic.clone(),
                    type_name,
                    log_time_ns: header.log_time,
                    data: data.into_owned(),
                });
            }
            Record::DataEnd(_) if !in_chunk => self.past_data_end = true,
            _ => {}
        }
        Ok(())
    }
}

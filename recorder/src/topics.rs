//! The topics a recording can hold: the publish-subscribe services of `bus-schema` with a known
//! payload, one MCAP channel each, named after the service.
//!
//! ```
//! use ssgc_recorder::topics::Kind;
//!
//! assert_eq!(Kind::parse_list("esg,aiding").unwrap(), vec![Kind::Esg, Kind::Aiding]);
//! assert_eq!(Kind::from_service("ssgc/truth"), Some(Kind::Truth));
//! assert!(Kind::parse_list("esg,control").is_err());
//! ```

use bus_schema::{
    qos, AidingSample, AttitudeSolution, EsgSample, ImuSample, StatusSample, TruthSample,
};

use crate::file::Encoding;
use crate::json::Payload;
use crate::proto::ProtoPayload;

/// One recordable topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Kind {
    /// `ssgc/aiding` (ranked before ESG: the aiding of a step is published before its sample).
    Aiding,
    /// `ssgc/esg`.
    Esg,
    /// `ssgc/imu` (grades `mems`, `fog`).
    Imu,
    /// `ssgc/truth`.
    Truth,
    /// `ssgc/attitude`.
    Attitude,
    /// `ssgc/status`.
    Status,
}

impl Kind {
    /// Every topic, in the order of a step.
    pub const ALL: [Kind; 6] = [
        Kind::Aiding,
        Kind::Esg,
        Kind::Imu,
        Kind::Truth,
        Kind::Attitude,
        Kind::Status,
    ];

    /// The inputs of the service: what a replay publishes by default.
    pub const INPUTS: [Kind; 2] = [Kind::Esg, Kind::Aiding];

    /// The service's outputs (`attitude`, `status`): written to chunks of their own, so that a
    /// replay of the inputs decompresses none of them.
    pub fn is_output(self) -> bool {
        matches!(self, Kind::Attitude | Kind::Status)
    }

    /// The iceoryx2 service name, also the MCAP channel topic.
    pub fn service(self) -> &'static str {
        match self {
            Kind::Esg => qos::ESG_SERVICE,
            Kind::Imu => qos::IMU_SERVICE,
            Kind::Aiding => qos::AIDING_SERVICE,
            Kind::Truth => qos::TRUTH_SERVICE,
            Kind::Attitude => qos::ATTITUDE_SERVICE,
            Kind::Status => qos::STATUS_SERVICE,
        }
    }

    /// The short name of the command lines (`esg`, `aiding`, …).
    pub fn short(self) -> &'static str {
        &self.service()["ssgc/".len()..]
    }

    /// The payload's schema name (its versioned type name).
    pub fn schema_name(self) -> &'static str {
        match self {
            Kind::Esg => EsgSample::SCHEMA_NAME,
            Kind::Imu => ImuSample::SCHEMA_NAME,
            Kind::Aiding => AidingSample::SCHEMA_NAME,
            Kind::Truth => TruthSample::SCHEMA_NAME,
            Kind::Attitude => AttitudeSolution::SCHEMA_NAME,
            Kind::Status => StatusSample::SCHEMA_NAME,
        }
    }

    /// The schema data of the payload: its `FileDescriptorSet` (protobuf) or its JSON Schema.
    pub fn schema(self, encoding: Encoding) -> Vec<u8> {
        fn of<T: Payload + ProtoPayload>(encoding: Encoding) -> Vec<u8> {
            match encoding {
                Encoding::Protobuf => T::file_descriptor_set(),
                Encoding::Json => crate::json::schema_bytes::<T>(),
            }
        }
        match self {
            Kind::Esg => of::<EsgSample>(encoding),
            Kind::Imu => of::<ImuSample>(encoding),
            Kind::Aiding => of::<AidingSample>(encoding),
            Kind::Truth => of::<TruthSample>(encoding),
            Kind::Attitude => of::<AttitudeSolution>(encoding),
            Kind::Status => of::<StatusSample>(encoding),
        }
    }

    /// Checks a protobuf schema's data against the payload's message
    /// ([`crate::proto::check_schema`]).
    pub fn check_proto_schema(self, data: &[u8]) -> Result<(), String> {
        use crate::proto::check_schema;
        match self {
            Kind::Esg => check_schema::<EsgSample>(data),
            Kind::Imu => check_schema::<ImuSample>(data),
            Kind::Aiding => check_schema::<AidingSample>(data),
            Kind::Truth => check_schema::<TruthSample>(data),
            Kind::Attitude => check_schema::<AttitudeSolution>(data),
            Kind::Status => check_schema::<StatusSample>(data),
        }
    }

    /// The topic of an iceoryx2 service name.
    pub fn from_service(name: &str) -> Option<Kind> {
        Self::ALL.into_iter().find(|k| k.service() == name)
    }

    /// The topic of a short name or a service name.
    pub fn from_name(name: &str) -> Option<Kind> {
        Self::ALL
            .into_iter()
            .find(|k| k.short() == name || k.service() == name)
    }

    /// A comma-separated list of topics (`esg,aiding`), without repeats, in the given order.
    pub fn parse_list(list: &str) -> Result<Vec<Kind>, String> {
        let mut kinds = Vec::new();
        for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let kind = Kind::from_name(name).ok_or_else(|| {
                format!(
                    "unknown service {name:?} (known: esg, imu, aiding, truth, attitude, status)"
                )
            })?;
            if !kinds.contains(&kind) {
                kinds.push(kind);
            }
        }
        if kinds.is_empty() {
            return Err("empty service list".to_owned());
        }
        Ok(kinds)
    }
}

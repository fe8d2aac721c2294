//! The part of the Foxglove WebSocket protocol (`foxglove.websocket.v1`,
//! github.com/foxglove/ws-protocol, docs/spec.md) a server of channels
//! needs: `serverInfo` and `advertise` on connect, `status`, the client's
//! `subscribe` and `unsubscribe`, and binary `messageData` frames. The
//! JSON is the SDK's own (its snapshots in `protocol/common/server`).

use serde::{Deserialize, Serialize};

/// The subprotocol names a client may offer, best first: the spec's, and
/// the name the Foxglove SDK 0.30 gives the same protocol.
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.websocket.v1", "foxglove.sdk.v1"];

/// Binary opcode of a `messageData` frame.
pub const MESSAGE_DATA: u8 = 0x01;

/// The subprotocol to answer an offer (a `Sec-WebSocket-Protocol` header's
/// comma-separated names) with, if it names one of [`SUBPROTOCOLS`].
pub fn choose(offered: &str) -> Option<&'static str> {
    let names: Vec<&str> = offered.split(',').map(str::trim).collect();
    SUBPROTOCOLS.into_iter().find(|p| names.contains(p))
}

/// One channel as `advertise` describes it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct Advert {
    pub id: u64,
    pub topic: String,
    pub encoding: String,
    pub schema_name: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub schema_encoding: Option<String>,
    /// The schema text (a JSON schema here; binary encodings would be base64).
    pub schema: String,
}

#[derive(Serialize)]
#[serde(tag = "op", rename_all = "camelCase")]
enum ServerMessage<'a> {
    #[serde(rename_all = "camelCase")]
    ServerInfo {
        name: &'a str,
        capabilities: [&'a str; 0],
        supported_encodings: [&'a str; 0],
        session_id: &'a str,
    },
    Advertise {
        channels: &'a [Advert],
    },
    Status {
        level: u8,
        message: &'a str,
    },
}

fn json(m: &ServerMessage) -> String {
    serde_json::to_string(m).expect("a server message is plain JSON")
}

/// `serverInfo`: the server's name, no capabilities (it only publishes).
pub fn server_info(name: &str, session_id: &str) -> String {
    json(&ServerMessage::ServerInfo {
        name,
        capabilities: [],
        supported_encodings: [],
        session_id,
    })
}

/// `advertise` of every channel.
pub fn advertise(channels: &[Advert]) -> String {
    json(&ServerMessage::Advertise { channels })
}

/// How serious a `status` is.
#[derive(Clone, Copy, Debug)]
pub enum Level {
    Warning = 1,
    Error = 2,
}

/// A `status` message, shown in Foxglove's problems panel.
pub fn status(level: Level, message: &str) -> String {
    json(&ServerMessage::Status {
        level: level as u8,
        message,
    })
}

/// A `messageData` frame: opcode, subscription id (u32 LE), log time
/// (u64 LE, Unix ns), the message.
pub fn message_data(subscription: u32, log_time: u64, msg: &[u8]) -> Vec<u8> {
    let mut f = Vec::with_capacity(13 + msg.len());
    f.push(MESSAGE_DATA);
    f.extend_from_slice(&subscription.to_le_bytes());
    f.extend_from_slice(&log_time.to_le_bytes());
    f.extend_from_slice(msg);
    f
}

/// One subscription a client asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct Subscription {
    pub id: u32,
    pub channel_id: u64,
}

/// What a client may send; the ops a publish-only server does not offer
/// are [`ClientMessage::Other`].
#[derive(Debug, PartialEq, Eq, Deserialize)]
#[serde(tag = "op", rename_all = "camelCase")]
pub enum ClientMessage {
    Subscribe {
        subscriptions: Vec<Subscription>,
    },
    #[serde(rename_all = "camelCase")]
    Unsubscribe {
        subscription_ids: Vec<u32>,
    },
    #[serde(other)]
    Other,
}

/// A client's text frame, or why it is not one of the protocol's.
pub fn parse(text: &str) -> Result<ClientMessage, serde_json::Error> {
    serde_json::from_str(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spec_name_is_chosen_first_and_a_foreign_offer_is_not() {
        assert_eq!(
            choose("foxglove.sdk.v1, foxglove.websocket.v1"),
            Some("foxglove.websocket.v1")
        );
        assert_eq!(choose("foxglove.sdk.v1"), Some("foxglove.sdk.v1"));
        assert_eq!(choose("foxglove.websocket.v1.1, chat"), None);
    }

    #[test]
    fn server_messages_are_the_sdks_json() {
        let info: serde_json::Value = serde_json::from_str(&server_info("s", "7")).unwrap();
        assert_eq!(
            info,
            serde_json::json!({"op": "serverInfo", "name": "s", "capabilities": [],
                "supportedEncodings": [], "sessionId": "7"})
        );
        let ad = advertise(&[Advert {
            id: 20,
            topic: "/t2".into(),
            encoding: "json".into(),
            schema_name: "t2-schema".into(),
            schema_encoding: Some("jsonschema".into()),
            schema: "{\"type\": \"object\"}".into(),
        }]);
        let ad: serde_json::Value = serde_json::from_str(&ad).unwrap();
        assert_eq!(
            ad,
            serde_json::json!({"op": "advertise", "channels": [{"id": 20, "topic": "/t2",
                "encoding": "json", "schemaName": "t2-schema", "schemaEncoding": "jsonschema",
                "schema": "{\"type\": \"object\"}"}]})
        );
        let st: serde_json::Value = serde_json::from_str(&status(Level::Warning, "slow")).unwrap();
        assert_eq!(
            st,
            serde_json::json!({"op": "status", "level": 1, "message": "slow"})
        );
    }

    #[test]
    fn a_message_data_frame_is_opcode_sub_time_payload() {
        let f = message_data(0x0403_0201, 0x0c0b_0a09_0807_0605, b"{}");
        assert_eq!(f, [1, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, b'{', b'}']);
    }

    #[test]
    fn client_ops_parse_and_an_unknown_one_is_other() {
        assert_eq!(
            parse(r#"{"op":"subscribe","subscriptions":[{"id":1,"channelId":5}]}"#).unwrap(),
            ClientMessage::Subscribe {
                subscriptions: vec![Subscription {
                    id: 1,
                    channel_id: 5
                }]
            }
        );
        assert_eq!(
            parse(r#"{"op":"unsubscribe","subscriptionIds":[1,2]}"#).unwrap(),
            ClientMessage::Unsubscribe {
                subscription_ids: vec![1, 2]
            }
        );
        assert_eq!(
            parse(r#"{"op":"getParameters","parameterNames":[]}"#).unwrap(),
            ClientMessage::Other
        );
        assert!(parse(r#"{"subscriptions":[]}"#).is_err());
    }
}

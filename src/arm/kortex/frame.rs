//! The Kortex framing on TCP 10000: an 8-byte magic, a 4-byte big-endian
//! length, then one serialized `Frame`; and the bit layout of the header's
//! four 32-bit words.

use super::framing::{Frame, Header};
use prost::Message;
use std::io::{Read, Write};

pub const MAGIC: [u8; 8] = [0x07, b'x', b'E', b't', b'R', b'o', b'K', 0x07];
/// A frame longer than this is refused (a garbled length, not a real call).
pub const MAX_FRAME: usize = 1 << 20;
pub const HEADER_VERSION: u8 = 1;
pub const SERVICE_VERSION: u8 = 1;

#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    #[error("bad magic {0:02x?}: expected {MAGIC:02x?}")]
    BadMagic([u8; 8]),
    #[error("frame length {0} bytes: expected at most {MAX_FRAME}")]
    TooLong(usize),
    #[error("frame does not decode: {0}")]
    Decode(#[from] prost::DecodeError),
    #[error("frame has no header")]
    NoHeader,
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

/// frame_info: bits 31-28 header version, 27-24 frame type, 23-16 device
/// id, 15-12 error code, 11-0 sub-error code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameInfo {
    pub version: u8,
    pub frame_type: u8,
    pub device_id: u8,
    pub error_code: u8,
    pub sub_error_code: u16,
}

impl FrameInfo {
    pub fn new(frame_type: u8) -> FrameInfo {
        FrameInfo {
            version: HEADER_VERSION,
            frame_type,
            device_id: 0,
            error_code: 0,
            sub_error_code: 0,
        }
    }
    pub fn pack(self) -> u32 {
        (u32::from(self.version & 0xf) << 28)
            | (u32::from(self.frame_type & 0xf) << 24)
            | (u32::from(self.device_id) << 16)
            | (u32::from(self.error_code & 0xf) << 12)
            | u32::from(self.sub_error_code & 0xfff)
    }
    pub fn unpack(w: u32) -> FrameInfo {
        FrameInfo {
            version: (w >> 28) as u8,
            frame_type: ((w >> 24) & 0xf) as u8,
            device_id: ((w >> 16) & 0xff) as u8,
            error_code: ((w >> 12) & 0xf) as u8,
            sub_error_code: (w & 0xfff) as u16,
        }
    }
}

/// service_info: bits 31-28 service version, 27-16 service id, 15-0 function id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceInfo {
    pub version: u8,
    pub service_id: u16,
    pub function_id: u16,
}

impl ServiceInfo {
    pub fn new(service_id: u16, function_id: u16) -> ServiceInfo {
        ServiceInfo {
            version: SERVICE_VERSION,
            service_id,
            function_id,
        }
    }
    pub fn pack(self) -> u32 {
        (u32::from(self.version & 0xf) << 28)
            | (u32::from(self.service_id & 0xfff) << 16)
            | u32::from(self.function_id)
    }
    pub fn unpack(w: u32) -> ServiceInfo {
        ServiceInfo {
            version: (w >> 28) as u8,
            service_id: ((w >> 16) & 0xfff) as u16,
            function_id: (w & 0xffff) as u16,
        }
    }
}

/// message_info: bits 31-16 session id, 15-0 message id (the notification
/// handle in a notification).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageInfo {
    pub session_id: u16,
    pub message_id: u16,
}

impl MessageInfo {
    pub fn pack(self) -> u32 {
        (u32::from(self.session_id) << 16) | u32::from(self.message_id)
    }
    pub fn unpack(w: u32) -> MessageInfo {
        MessageInfo {
            session_id: (w >> 16) as u16,
            message_id: (w & 0xffff) as u16,
        }
    }
}

/// payload_info: bits 23-0 the payload's length.
pub fn payload_info(len: usize) -> u32 {
    (len as u32) & 0x00ff_ffff
}

/// One frame with its header words unpacked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    pub frame: FrameInfo,
    pub service: ServiceInfo,
    pub message: MessageInfo,
    pub payload: Vec<u8>,
}

impl Packet {
    pub fn to_frame(&self) -> Frame {
        Frame {
            header: Some(Header {
                frame_info: self.frame.pack(),
                service_info: self.service.pack(),
                message_info: self.message.pack(),
                payload_info: payload_info(self.payload.len()),
            }),
            payload: self.payload.clone(),
        }
    }
    pub fn from_frame(f: Frame) -> Result<Packet, FrameError> {
        let h = f.header.ok_or(FrameError::NoHeader)?;
        Ok(Packet {
            frame: FrameInfo::unpack(h.frame_info),
            service: ServiceInfo::unpack(h.service_info),
            message: MessageInfo::unpack(h.message_info),
            payload: f.payload,
        })
    }
}

/// The bytes on the wire for one packet: magic, length, Frame.
pub fn encode(p: &Packet) -> Vec<u8> {
    let body = p.to_frame().encode_to_vec();
    let mut out = Vec::with_capacity(12 + body.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&(body.len() as u32).to_be_bytes());
    out.extend_from_slice(&body);
    out
}

pub fn write(w: &mut impl Write, p: &Packet) -> Result<(), FrameError> {
    w.write_all(&encode(p))?;
    w.flush()?;
    Ok(())
}

/// Reads one packet; a bad magic, a length over `MAX_FRAME`, a short read or
/// a Frame that does not decode is an error.
pub fn read(r: &mut impl Read) -> Result<Packet, FrameError> {
    let mut magic = [0u8; 8];
    r.read_exact(&mut magic)?;
    if magic != MAGIC {
        return Err(FrameError::BadMagic(magic));
    }
    let mut len = [0u8; 4];
    r.read_exact(&mut len)?;
    let len = u32::from_be_bytes(len) as usize;
    if len > MAX_FRAME {
        return Err(FrameError::TooLong(len));
    }
    let mut body = vec![0u8; len];
    r.read_exact(&mut body)?;
    Packet::from_frame(Frame::decode(body.as_slice())?)
}

#[cfg(test)]
mod tests {
    use super::super::framing::{FRAME_TYPE_NOTIFICATION, FRAME_TYPE_REQUEST, FRAME_TYPE_RESPONSE};
    use super::*;

    fn packet() -> Packet {
        Packet {
            frame: FrameInfo::new(FRAME_TYPE_REQUEST),
            service: ServiceInfo::new(2, 226),
            message: MessageInfo {
                session_id: 7,
                message_id: 65535,
            },
            payload: vec![1, 2, 3, 250],
        }
    }

    #[test]
    fn header_words_pack_as_the_notes_say() {
        // Base.ExecuteWaypointTrajectory: (1 << 28) | (2 << 16) | 226.
        assert_eq!(ServiceInfo::new(2, 226).pack(), 0x1002_00e2);
        assert_eq!(ServiceInfo::new(1, 1).pack(), 0x1001_0001);
        assert_eq!(ServiceInfo::unpack(0x1002_00e2), ServiceInfo::new(2, 226));
        let fi = FrameInfo {
            version: 1,
            frame_type: 2,
            device_id: 0,
            error_code: 1,
            sub_error_code: 56,
        };
        assert_eq!(fi.pack(), (1 << 28) | (2 << 24) | (1 << 12) | 56);
        assert_eq!(FrameInfo::unpack(fi.pack()), fi);
        let fi = FrameInfo {
            device_id: 0xab,
            sub_error_code: 0xfff,
            ..fi
        };
        assert_eq!(fi.pack(), 0x12ab_1fff);
        let mi = MessageInfo {
            session_id: 0x1234,
            message_id: 0xbeef,
        };
        assert_eq!(mi.pack(), 0x1234_beef);
        assert_eq!(MessageInfo::unpack(0x1234_beef), mi);
        assert_eq!(payload_info(300), 300);
        assert_eq!(payload_info(0x0100_0005), 5, "24 bits only");
    }

    #[test]
    fn a_request_is_the_bytes_the_public_codecs_send() {
        // Written out by hand from the notes' layout (framing.rs), not from prost:
        // magic, length 28, Frame { header (1) = 20 bytes, payload (2) = 4 bytes }.
        let header = [
            0x0d, 0x00, 0x00, 0x00, 0x11, // frame_info = 1: version 1, request (1)
            0x15, 0xff, 0xff, 0x07, 0x00, // message_info = 2: session 7, message 65535
            0x1d, 0xe2, 0x00, 0x02, 0x10, // service_info = 3: Base (2), rpc 226
            0x25, 0x04, 0x00, 0x00, 0x00, // payload_info = 4: 4 bytes
        ];
        let mut wire = MAGIC.to_vec();
        wire.extend([0, 0, 0, 28, 0x0a, 20]);
        wire.extend(header);
        wire.extend([0x12, 4, 1, 2, 3, 250]);
        assert_eq!(encode(&packet()), wire);
        // A response (3) and a notification (5) come back as such.
        for (kind, nibble) in [(FRAME_TYPE_RESPONSE, 0x13), (FRAME_TYPE_NOTIFICATION, 0x15)] {
            let mut reply = wire.clone();
            reply[12 + 2 + 4] = nibble;
            assert_eq!(read(&mut reply.as_slice()).unwrap().frame.frame_type, kind);
        }
    }

    #[test]
    fn packets_round_trip_through_the_wire() {
        let p = packet();
        let bytes = encode(&p);
        assert_eq!(&bytes[..8], &MAGIC);
        let len = u32::from_be_bytes(bytes[8..12].try_into().unwrap()) as usize;
        assert_eq!(len, bytes.len() - 12);
        let back = read(&mut bytes.as_slice()).unwrap();
        assert_eq!(back, p);
        // Two in a row.
        let mut two = encode(&p);
        two.extend(encode(&Packet {
            payload: vec![],
            ..p.clone()
        }));
        let mut r = two.as_slice();
        assert_eq!(read(&mut r).unwrap(), p);
        assert!(read(&mut r).unwrap().payload.is_empty());
        assert!(r.is_empty());
    }

    #[test]
    fn truncated_garbage_and_oversized_input_are_errors() {
        let bytes = encode(&packet());
        for cut in [0, 4, 8, 11, 12, bytes.len() - 1] {
            assert!(read(&mut &bytes[..cut]).is_err(), "cut at {cut}");
        }
        let mut bad = bytes.clone();
        bad[1] = b'X';
        assert!(matches!(
            read(&mut bad.as_slice()),
            Err(FrameError::BadMagic(_))
        ));
        let mut long = MAGIC.to_vec();
        long.extend_from_slice(&((MAX_FRAME as u32) + 1).to_be_bytes());
        assert!(matches!(
            read(&mut long.as_slice()),
            Err(FrameError::TooLong(_))
        ));
        let mut garbage = MAGIC.to_vec();
        garbage.extend_from_slice(&4u32.to_be_bytes());
        garbage.extend_from_slice(&[0xff, 0xff, 0xff, 0xff]);
        assert!(matches!(
            read(&mut garbage.as_slice()),
            Err(FrameError::Decode(_))
        ));
        let mut headless = MAGIC.to_vec();
        headless.extend_from_slice(&0u32.to_be_bytes());
        assert!(matches!(
            read(&mut headless.as_slice()),
            Err(FrameError::NoHeader)
        ));
    }
}

//! DDS-Security the SROS2 way: the nodes authenticate, are access-controlled and encrypt when
//! the environment asks for it, with the keystore layout and variables of ROS 2.
//!
//! - `ROS_SECURITY_ENABLE=true` turns it on (exactly `true`, as in rcl).
//! - `ROS_SECURITY_KEYSTORE` is the keystore folder; the enclave `E` (`--ros-args --enclave E`,
//!   overridden by `ROS_SECURITY_ENCLAVE_OVERRIDE`, default `/`) is the folder
//!   `$ROS_SECURITY_KEYSTORE/enclaves/E` with the six files of [`ENCLAVE_FILES`].
//! - `ROS_SECURITY_STRATEGY=Enforce` refuses to start when the enclave cannot be used;
//!   otherwise (Permissive, the default) the node says why and runs without security.
//!
//! [`create_keystore`] and [`create_enclave`] make a keystore without a ROS install
//! (`corti security create-keystore`, `create-enclave`): one certificate authority on P-256
//! for identities and permissions, a governance document, and per enclave a key, a
//! certificate whose subject is `CN=<enclave>`, and permissions signed by the authority.
//!
//! The governance (`governance_xml`) admits authenticated participants only, with join,
//! read and write access control on every topic, and encrypts discovery and liveliness. It
//! does **not** sign or encrypt the messages themselves (RTPS, submessage and payload
//! protection `NONE`), where SROS2's default governance encrypts every topic's data: with
//! RustDDS 0.15.1 any of those protections makes every secured participant fail to decode
//! the others' messages (AES-GCM/GMAC verification fails, `ring` "Unspecified", tens of
//! thousands of times in 20 s) and nothing is delivered, with this keystore and with
//! RustDDS's own example certificates alike. So a participant that is not in the keystore
//! cannot discover, join or be matched with the nodes, but the data on the wire is readable,
//! and packets forged under a matched participant's GUID are not detected. A keystore made
//! by `ros2 security create_keystore` (data encrypted) does not work with these nodes.

use std::path::{Path, PathBuf};

use openssl::asn1::Asn1Time;
use openssl::bn::{BigNum, MsbOption};
use openssl::ec::{EcGroup, EcKey};
use openssl::error::ErrorStack;
use openssl::hash::MessageDigest;
use openssl::nid::Nid;
use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
use openssl::pkey::{PKey, Private};
use openssl::stack::Stack;
use openssl::x509::extension::{BasicConstraints, KeyUsage};
use openssl::x509::{X509Name, X509NameBuilder, X509};

/// The files an enclave folder must hold (the names of rmw_dds_common and RustDDS).
pub const ENCLAVE_FILES: [&str; 6] =
    ["identity_ca.cert.pem", "cert.pem", "key.pem", "permissions_ca.cert.pem", "governance.p7s", "permissions.p7s"];

/// How long the certificates and permissions of a new keystore are valid, days.
pub const VALID_DAYS: u32 = 3650;

/// The DDS domains the documents of a new keystore cover: every ROS domain id.
pub const DOMAINS: (u16, u16) = (0, 232);

/// Why security could not be set up, or a keystore not made.
#[derive(Debug, thiserror::Error)]
pub enum SecurityError {
    /// `ROS_SECURITY_ENABLE=true` without `ROS_SECURITY_KEYSTORE`.
    #[error("ROS_SECURITY_ENABLE is true but ROS_SECURITY_KEYSTORE is not set (the keystore folder)")]
    NoKeystore,
    /// An enclave name that is not an absolute ROS name.
    #[error("enclave {0:?} must be an absolute name like /corti or /corti/cochlea (letters, digits, _ and /)")]
    BadEnclave(String),
    /// The enclave folder lacks a file.
    #[error("enclave {enclave} has no {file} (looked in {dir}); create it with `corti security create-enclave`")]
    MissingFile {
        /// The enclave's name.
        enclave: String,
        /// The missing file.
        file: &'static str,
        /// The enclave folder.
        dir: PathBuf,
    },
    /// A file of the keystore could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What failed.
        source: std::io::Error,
    },
    /// Creating a keystore where one already is.
    #[error("{0} exists already: a keystore's authority is never overwritten")]
    Exists(PathBuf),
    /// OpenSSL refused a key, certificate or signature.
    #[error("OpenSSL: {0}")]
    Crypto(#[from] ErrorStack),
}

/// `ROS_SECURITY_STRATEGY`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// `Enforce`: no security, no node.
    Enforce,
    /// Anything else: without a usable enclave the node runs unsecured, and says so.
    Permissive,
}

/// What the environment asks of a participant.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Plan {
    /// Security is off (`ROS_SECURITY_ENABLE` is not `true`).
    Off,
    /// DDS-Security with the files of this enclave.
    Secure {
        /// The enclave's name (`/corti`).
        enclave: String,
        /// Its folder.
        dir: PathBuf,
    },
    /// Security was asked for, the enclave cannot be used and the strategy is permissive:
    /// the participant runs unsecured, for this reason (to be said to the operator).
    Unsecured(String),
}

/// The plan for a participant from the environment `var` (e.g. `|k| std::env::var(k).ok()`)
/// and the `--enclave` of its `--ros-args`. Errors under `Enforce` only.
pub fn plan(var: impl Fn(&str) -> Option<String>, enclave_arg: Option<&str>) -> Result<Plan, SecurityError> {
    if var("ROS_SECURITY_ENABLE").as_deref() != Some("true") {
        return Ok(Plan::Off);
    }
    let strategy = if var("ROS_SECURITY_STRATEGY").as_deref() == Some("Enforce") {
        Strategy::Enforce
    } else {
        Strategy::Permissive
    };
    let found = enclave_dir(&var, enclave_arg);
    match (found, strategy) {
        (Ok((enclave, dir)), _) => Ok(Plan::Secure { enclave, dir }),
        (Err(e), Strategy::Enforce) => Err(e),
        (Err(e), Strategy::Permissive) => {
            Ok(Plan::Unsecured(format!("{e}; running without DDS-Security (ROS_SECURITY_STRATEGY is not Enforce)")))
        }
    }
}

/// The enclave's name and folder, with every file of [`ENCLAVE_FILES`] present.
fn enclave_dir(
    var: &impl Fn(&str) -> Option<String>,
    enclave_arg: Option<&str>,
) -> Result<(String, PathBuf), SecurityError> {
    let keystore = var("ROS_SECURITY_KEYSTORE").filter(|k| !k.trim().is_empty()).ok_or(SecurityError::NoKeystore)?;
    let name = var("ROS_SECURITY_ENCLAVE_OVERRIDE")
        .filter(|e| !e.is_empty())
        .or_else(|| enclave_arg.map(str::to_string))
        .unwrap_or_else(|| "/".to_string());
    let dir = enclave_path(Path::new(&keystore), &name)?;
    for file in ENCLAVE_FILES {
        if !dir.join(file).is_file() {
            return Err(SecurityError::MissingFile { enclave: name, file, dir });
        }
    }
    Ok((name, dir))
}

/// `keystore/enclaves/<name>` for an absolute enclave name (`/` is `enclaves/` itself).
pub fn enclave_path(keystore: &Path, name: &str) -> Result<PathBuf, SecurityError> {
    let ok = name.starts_with('/')
        && name.split('/').skip(1).all(|part| part.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
        && (name == "/" || !name.ends_with('/'))
        && !name.contains("//");
    if !ok {
        return Err(SecurityError::BadEnclave(name.to_string()));
    }
    let mut dir = keystore.join("enclaves");
    for part in name.split('/').filter(|p| !p.is_empty()) {
        dir.push(part);
    }
    Ok(dir)
}

/// The authority's files in a keystore.
const CA_CERT: &str = "public/ca.cert.pem";
const CA_KEY: &str = "private/ca.key.pem";

/// Makes a keystore in `dir` (created if missing; refused if it holds an authority already):
/// `public/` and `private/` with the authority (one P-256 key for identities and permissions,
/// also under SROS2's `identity_ca` and `permissions_ca` names), and `enclaves/` with the
/// signed governance document.
pub fn create_keystore(dir: &Path) -> Result<(), SecurityError> {
    if dir.join(CA_KEY).exists() {
        return Err(SecurityError::Exists(dir.join(CA_KEY)));
    }
    let key = new_key()?;
    let ca = certificate("corti keystore authority", &key, None)?;
    let cert_pem = ca.to_pem()?;
    let key_pem = key.private_key_to_pem_pkcs8()?;
    for name in ["ca", "identity_ca", "permissions_ca"] {
        write(&dir.join(format!("public/{name}.cert.pem")), &cert_pem, false)?;
        write(&dir.join(format!("private/{name}.key.pem")), &key_pem, true)?;
    }
    let governance = governance_xml();
    write(&dir.join("enclaves/governance.xml"), governance.as_bytes(), false)?;
    write(&dir.join("enclaves/governance.p7s"), &smime_sign(governance.as_bytes(), &ca, &key)?, false)?;
    Ok(())
}

/// The DDS topics every ROS 2 node of this suite uses besides its own: the graph
/// (`ros_discovery_info`), `/rosout`, `/parameter_events` and its parameter services.
pub const ROS_GRAPH_TOPICS: [&str; 4] = ["ros_discovery_info", "rt/rosout", "rt/parameter_events", "r?/*parameter*"];

/// Makes the enclave `name` in the keystore `keystore`: a new key, its certificate
/// (`CN=<name>`) signed by the authority, permissions for `topics` (DDS topic name patterns;
/// `["*"]` is every topic; [`ROS_GRAPH_TOPICS`] are added to any other list) to publish and
/// subscribe in every ROS domain, signed, and copies of the authority's certificate and the
/// governance. Returns the enclave's folder.
pub fn create_enclave(keystore: &Path, name: &str, topics: &[String]) -> Result<PathBuf, SecurityError> {
    let mut topics = topics.to_vec();
    if !topics.iter().any(|t| t == "*") {
        topics.extend(ROS_GRAPH_TOPICS.iter().map(|t| t.to_string()));
    }
    let dir = enclave_path(keystore, name)?;
    let ca = X509::from_pem(&read(&keystore.join(CA_CERT))?)?;
    let ca_key = PKey::private_key_from_pem(&read(&keystore.join(CA_KEY))?)?;
    let governance = read(&keystore.join("enclaves/governance.p7s"))?;
    let key = new_key()?;
    let cert = certificate(name, &key, Some((&ca, &ca_key)))?;
    let permissions = permissions_xml(name, &topics, std::time::SystemTime::now());
    write(&dir.join("key.pem"), &key.private_key_to_pem_pkcs8()?, true)?;
    write(&dir.join("cert.pem"), &cert.to_pem()?, false)?;
    write(&dir.join("identity_ca.cert.pem"), &ca.to_pem()?, false)?;
    write(&dir.join("permissions_ca.cert.pem"), &ca.to_pem()?, false)?;
    write(&dir.join("governance.p7s"), &governance, false)?;
    write(&dir.join("permissions.xml"), permissions.as_bytes(), false)?;
    write(&dir.join("permissions.p7s"), &smime_sign(permissions.as_bytes(), &ca, &ca_key)?, false)?;
    Ok(dir)
}

fn new_key() -> Result<PKey<Private>, ErrorStack> {
    let group = EcGroup::from_curve_name(Nid::X9_62_PRIME256V1)?;
    PKey::from_ec_key(EcKey::generate(&group)?)
}

fn common_name(cn: &str) -> Result<X509Name, ErrorStack> {
    let mut b = X509NameBuilder::new()?;
    b.append_entry_by_nid(Nid::COMMONNAME, cn)?;
    Ok(b.build())
}

/// An X.509 v3 certificate for `key` with subject `CN=cn`: self-signed and a CA without
/// `issuer`, else signed by the issuer (certificate, key) as an end entity. SHA-256.
fn certificate(cn: &str, key: &PKey<Private>, issuer: Option<(&X509, &PKey<Private>)>) -> Result<X509, ErrorStack> {
    let mut b = X509::builder()?;
    b.set_version(2)?;
    let mut serial = BigNum::new()?;
    serial.rand(127, MsbOption::MAYBE_ZERO, false)?;
    b.set_serial_number(serial.to_asn1_integer()?.as_ref())?;
    let subject = common_name(cn)?;
    b.set_subject_name(&subject)?;
    b.set_pubkey(key)?;
    b.set_not_before(Asn1Time::days_from_now(0)?.as_ref())?;
    b.set_not_after(Asn1Time::days_from_now(VALID_DAYS)?.as_ref())?;
    match issuer {
        None => {
            b.set_issuer_name(&subject)?;
            b.append_extension(BasicConstraints::new().critical().ca().build()?)?;
            b.append_extension(KeyUsage::new().critical().key_cert_sign().crl_sign().digital_signature().build()?)?;
            b.sign(key, MessageDigest::sha256())?;
        }
        Some((ca, ca_key)) => {
            b.set_issuer_name(ca.subject_name())?;
            b.append_extension(BasicConstraints::new().critical().build()?)?;
            b.append_extension(KeyUsage::new().critical().digital_signature().key_agreement().build()?)?;
            b.sign(ca_key, MessageDigest::sha256())?;
        }
    }
    Ok(b.build())
}

/// `doc` signed by `cert`/`key` as S/MIME, clear-signed (multipart/signed, the text as
/// `text/plain`): what `openssl smime -sign -text` writes and DDS-Security reads.
fn smime_sign(doc: &[u8], cert: &X509, key: &PKey<Private>) -> Result<Vec<u8>, ErrorStack> {
    let flags = Pkcs7Flags::DETACHED | Pkcs7Flags::TEXT;
    let certs = Stack::new()?;
    let p7 = Pkcs7::sign(cert, key, &certs, doc, flags)?;
    p7.to_smime(doc, flags)
}

/// The governance for every ROS domain: SROS2's default access rules, discovery and
/// liveliness encrypted, messages unprotected (why: the module's doc).
fn governance_xml() -> String {
    let (lo, hi) = DOMAINS;
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id_range><min>{lo}</min><max>{hi}</max></id_range>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>NONE</metadata_protection_kind>
          <data_protection_kind>NONE</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"#
    )
}

/// The permissions of enclave `name`: publish and subscribe `topics` in every ROS domain,
/// from `now` for [`VALID_DAYS`], nothing else.
fn permissions_xml(name: &str, topics: &[String], now: std::time::SystemTime) -> String {
    let (lo, hi) = DOMAINS;
    let secs = now.duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let from = utc_timestamp(secs);
    let until = utc_timestamp(secs + u64::from(VALID_DAYS) * 86_400);
    let list: String = topics.iter().map(|t| format!("<topic>{}</topic>", xml_escape(t))).collect();
    let name = xml_escape(name);
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="{name}">
      <subject_name>CN={name}</subject_name>
      <validity>
        <not_before>{from}</not_before>
        <not_after>{until}</not_after>
      </validity>
      <allow_rule>
        <domains>
          <id_range><min>{lo}</min><max>{hi}</max></id_range>
        </domains>
        <publish><topics>{list}</topics></publish>
        <subscribe><topics>{list}</topics></subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"#
    )
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// `YYYY-MM-DDTHH:MM:SS` (UTC) of `secs` since 1970 (the proleptic Gregorian calendar).
fn utc_timestamp(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm, eras of 400 years).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}", rem / 3600, rem % 3600 / 60, rem % 60)
}

fn read(path: &Path) -> Result<Vec<u8>, SecurityError> {
    std::fs::read(path).map_err(|source| SecurityError::Io { path: path.to_path_buf(), source })
}

/// Writes `bytes` to `path` (its folder created), never over an existing file; `secret`
/// files are readable by their owner only.
fn write(path: &Path, bytes: &[u8], secret: bool) -> Result<(), SecurityError> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let io = |source| SecurityError::Io { path: path.to_path_buf(), source };
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(io)?;
    }
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(if secret { 0o600 } else { 0o644 })
        .open(path)
        .map_err(io)?;
    f.write_all(bytes).map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: HashMap<String, String> = pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        move |k| m.get(k).cloned()
    }

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("corti-security-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn security_is_off_unless_enable_is_exactly_true() {
        for v in ["", "1", "True", "yes"] {
            assert_eq!(plan(env(&[("ROS_SECURITY_ENABLE", v)]), None).unwrap(), Plan::Off, "{v:?}");
        }
        assert_eq!(plan(env(&[]), Some("/x")).unwrap(), Plan::Off);
    }

    #[test]
    fn enforce_refuses_what_permissive_runs_without() {
        let ks = scratch("strategy");
        let ks_s = ks.to_string_lossy().to_string();
        let base = [("ROS_SECURITY_ENABLE", "true"), ("ROS_SECURITY_KEYSTORE", ks_s.as_str())];
        let enforce = [base.as_slice(), &[("ROS_SECURITY_STRATEGY", "Enforce")]].concat();
        // No such enclave: refused by its missing file under Enforce, said and run unsecured otherwise.
        let e = plan(env(&enforce), Some("/corti")).unwrap_err();
        assert!(e.to_string().contains("/corti") && e.to_string().contains("identity_ca.cert.pem"), "{e}");
        match plan(env(&base), Some("/corti")).unwrap() {
            Plan::Unsecured(why) => assert!(why.contains("without DDS-Security"), "{why}"),
            p => panic!("{p:?}"),
        }
        // No keystore variable.
        let e = plan(env(&[("ROS_SECURITY_ENABLE", "true"), ("ROS_SECURITY_STRATEGY", "Enforce")]), None).unwrap_err();
        assert!(e.to_string().contains("ROS_SECURITY_KEYSTORE"), "{e}");
        // A made enclave is found; the override wins over --enclave.
        create_keystore(&ks).unwrap();
        let dir = create_enclave(&ks, "/corti/cochlea", &["*".into()]).unwrap();
        let with_override = [enforce.as_slice(), &[("ROS_SECURITY_ENCLAVE_OVERRIDE", "/corti/cochlea")]].concat();
        assert_eq!(
            plan(env(&with_override), Some("/elsewhere")).unwrap(),
            Plan::Secure { enclave: "/corti/cochlea".into(), dir: dir.clone() }
        );
        assert_eq!(
            plan(env(&enforce), Some("/corti/cochlea")).unwrap(),
            Plan::Secure { enclave: "/corti/cochlea".into(), dir }
        );
        std::fs::remove_dir_all(ks).ok();
    }

    #[test]
    fn enclave_names_are_absolute_ros_names() {
        let ks = Path::new("/k");
        assert_eq!(enclave_path(ks, "/").unwrap(), Path::new("/k/enclaves"));
        assert_eq!(enclave_path(ks, "/a/b_1").unwrap(), Path::new("/k/enclaves/a/b_1"));
        for bad in ["", "a", "/a/", "/a//b", "/../x", "/a/../../etc", "/a b"] {
            assert!(matches!(enclave_path(ks, bad), Err(SecurityError::BadEnclave(_))), "{bad:?}");
        }
    }

    /// The keystore's documents verify against its authority with OpenSSL's own S/MIME
    /// reader, the enclave's certificate chains to it, and the authority is never overwritten.
    #[test]
    fn a_new_keystore_verifies_and_is_never_overwritten() {
        let ks = scratch("keystore");
        create_keystore(&ks).unwrap();
        let dir = create_enclave(&ks, "/corti", &["*".into()]).unwrap();
        let ca = X509::from_pem(&std::fs::read(ks.join(CA_CERT)).unwrap()).unwrap();
        let mut store = openssl::x509::store::X509StoreBuilder::new().unwrap();
        store.add_cert(ca.clone()).unwrap();
        let store = store.build();
        for doc in ["governance", "permissions"] {
            let smime = std::fs::read(dir.join(format!("{doc}.p7s"))).unwrap();
            let (p7, content) = Pkcs7::from_smime(&smime).unwrap();
            let mut out = Vec::new();
            p7.verify(&Stack::new().unwrap(), &store, content.as_deref(), Some(&mut out), Pkcs7Flags::TEXT).unwrap();
            let xml = String::from_utf8(out).unwrap();
            assert!(xml.contains("<dds"), "{doc}: {xml}");
        }
        let cert = X509::from_pem(&std::fs::read(dir.join("cert.pem")).unwrap()).unwrap();
        assert!(cert.verify(ca.public_key().unwrap().as_ref()).unwrap());
        let cn = cert.subject_name().entries_by_nid(Nid::COMMONNAME).next().unwrap().data().as_slice().to_vec();
        assert_eq!(cn, b"/corti");
        let perms = std::fs::read_to_string(dir.join("permissions.xml")).unwrap();
        assert!(perms.contains("<subject_name>CN=/corti</subject_name>") && perms.contains("<topic>*</topic>"));
        use std::os::unix::fs::PermissionsExt;
        assert_eq!(std::fs::metadata(dir.join("key.pem")).unwrap().permissions().mode() & 0o077, 0);
        // A list of topics gets the ROS graph's besides.
        let listener = create_enclave(&ks, "/listener", &["rt/left/characteristic_place".into()]).unwrap();
        let perms = std::fs::read_to_string(listener.join("permissions.xml")).unwrap();
        for t in ["rt/left/characteristic_place"].iter().chain(ROS_GRAPH_TOPICS.iter()) {
            assert!(perms.contains(&format!("<topic>{t}</topic>")), "{t}: {perms}");
        }
        assert!(!perms.contains("<topic>*</topic>"), "{perms}");
        assert!(matches!(create_keystore(&ks), Err(SecurityError::Exists(_))));
        assert!(matches!(create_enclave(&ks, "/corti", &["*".into()]), Err(SecurityError::Io { .. })));
        std::fs::remove_dir_all(ks).ok();
    }

    #[test]
    fn timestamps_are_utc_civil_dates() {
        assert_eq!(utc_timestamp(0), "1970-01-01T00:00:00");
        assert_eq!(utc_timestamp(951_782_400), "2000-02-29T00:00:00");
        assert_eq!(utc_timestamp(1_798_000_000), "2026-12-23T04:26:40");
        assert_eq!(utc_timestamp(4_102_444_799), "2099-12-31T23:59:59");
    }
}

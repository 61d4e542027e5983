// session_file.hpp — one capture session as one HDF5 file: a durable journal that viewers can
// read while capture writes (SWMR), and that a restarted daemon resumes from.
//
// Layout of format_version 2 (docs/file-format.md is the reference a user reads; this is the
// contract). Format 1 files (no per-frame attributes, a (P, B) table, integer states) still read.
//   /                      attributes: format "brrdf-session", format_version 2, session_id, name,
//                          material, software_version, software_commit, host, created_utc;
//                          NeXus-style NX_class "NXroot", default "table"
//   /metadata/plan_json, /metadata/rig_config_toml   scalar strings, written once
//   /metadata/daemon_config_toml                     scalar string, when the writer had one
//   /metadata/devices      compound (role, model, serial, firmware, uri), written once
//   /pairs                 (P, 2) float64 [excitation_nm, emission_nm], attribute units "nm"
//   /angles_deg            planned turntable angles, float64
//   /axes/theta_h_deg, /axes/theta_d_deg, /axes/phi_d_deg   bin centres of the table, and
//   /axes/excitation_nm, /axes/emission_nm (P): HDF5 dimension scales of the table's axes
//   /frames/pixels         (N, H, W) uint16 DN, unlimited N, chunk (1, H, W), Fletcher32
//                          (+ shuffle + gzip-1, or blosc-lz4 with byte shuffle, when compressed)
//   /frames/index          (N) compound FrameRecord, unlimited
//   /frames/attributes/*   (N) one dataset per per-frame attribute, as areaDetector's HDF5 writer
//                          keeps NDAttributes: exposure read back, camera temperature, both
//                          filters' wavelengths read back, the LED wheel's slot read back
//   /steps                 (S) compound StepRecord, unlimited — a step is done iff it is here
//   /states                (M) compound StateRecord (state: an HDF5 enum of brrdf.v1.SessionState)
//   /decisions, /notices   (D) fixed-length strings (1024 B), unlimited
//   /checks                (G) compound GeometricCheck: every fit of the turntable-angle and
//                          sphere-position checks, with its verdict (format 2)
//   /table                 NXdata: mean, variance (P, N, N, N) float32, chunk (1, N, N, N); count
//                          uint32; state uint8 enum (empty, measured, filled, reconstructed);
//                          dimensions scaled by /axes/*
//   /calibration           attributes path, sha256; /calibration/file (bytes) uint8: the calibration
//                          file the session used, copied in (absent: uncalibrated, root attribute
//                          calibration = "uncalibrated")
//   /pca/mean (P), /pca/basis (n, P), /pca/eigenvalues (n), /pca/selected_pairs (k) int32 —
//                          extendible up to P, empty until the adaptive plan decides
//
// Every dataset is created in create(): HDF5 1.10's SWMR writer cannot add objects later.
// Errors are StoreError naming the file and what failed; no HDF5 error stack is printed.
#pragma once

#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace brrdf::store {

class StoreError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// One device as it identified itself when the session started.
struct DeviceRecord {
  std::string role;      ///< "turntable", "illumination_filter", "detection_filter", "led_wheel", "camera"
  std::string model;
  std::string serial;
  std::string firmware;
  std::string uri;
};

/// Written once, at creation.
struct SessionMetadata {
  std::string sessionId;
  std::string name;
  std::string material;
  std::string softwareVersion;
  std::string softwareCommit;    ///< the source commit it was built from ("" unknown)
  std::string host;              ///< the machine that wrote it ("" unknown)
  std::string createdUtc;        ///< ISO 8601
  std::string planJson;          ///< the brrdf.v1.Plan as protobuf JSON
  std::string rigConfigToml;     ///< the rig config the daemon ran with, verbatim
  /// The daemon config (brrdfd.toml) it ran with, verbatim: the [sensor] noise model of the HDR
  /// merge among it. Empty in files written before it was recorded (and by in-process runs).
  std::string daemonConfigToml;
  std::vector<DeviceRecord> devices;
  std::vector<double> excitationNm;  ///< pair p = (excitationNm[p], emissionNm[p])
  std::vector<double> emissionNm;
  std::vector<double> anglesDeg;     ///< the plan's turntable angles
  int tableResolution = 32;          ///< N: the table has N³ Rusinkiewicz bins per pair
  int frameWidthPx = 0;
  int frameHeightPx = 0;
  double estimatedRigTimeS = 0;      ///< the plan's rig-time estimate at creation (0: not recorded)
  double fullPlanRigTimeS = 0;       ///< what a FULL plan of the same angles and pairs would take
  /// The radiometric calibration the table is scaled and corrected with (store/calibration_file.hpp):
  /// where it was, its SHA-256, and the file itself copied in (/calibration). Empty path:
  /// uncalibrated (the root attribute `calibration` then says so).
  std::string calibrationPath;
  std::string calibrationSha256;
  std::vector<std::uint8_t> calibrationFile;
};

/// How /frames/pixels is compressed (Fletcher32 is always on, after the compressor).
enum class FrameCompression {
  kNone,   ///< raw chunks
  kGzip,   ///< HDF5's shuffle + deflate level 1 (built in; zlib-bound, ~110 MB/s)
  kBlosc,  ///< HDF5 filter 32001 (hdf5-blosc): blosc level 5, byte shuffle, lz4. Needs the
           ///< filter plugin (Debian: hdf5-filter-plugin-blosc-serial); create() fails without it
};

/// "none", "gzip", "blosc".
std::string_view frameCompressionName(FrameCompression c);

struct CreateOptions {
  FrameCompression frameCompression = FrameCompression::kNone;  ///< on /frames/pixels
};

/// One camera frame. Dark frames have dark = true and pairIndex = −1.
struct FrameRecord {
  static constexpr double kUnknown = std::numeric_limits<double>::quiet_NaN();

  std::uint64_t step = 0;          ///< the step (index into the plan's executable steps) it belongs to
  std::int32_t pairIndex = -1;     ///< row of /pairs, −1 for a dark frame
  double turntableDeg = 0.0;
  double exposureUs = 0.0;         ///< the exposure the plan asked for
  bool dark = false;
  std::uint64_t cameraFrameId = 0; ///< the camera's own block id
  double rigTimeS = 0.0;           ///< the rig's clock when the frame was read out
  // Read back from the devices (/frames/attributes; NaN / −1 when a device could not say, and
  // in format 1 files, which did not record them):
  double exposureSetUs = kUnknown;        ///< the exposure the camera reports it used
  double cameraTemperatureC = kUnknown;   ///< sensor temperature when the frame was taken
  double illuminationNm = kUnknown;       ///< the illumination filter's wavelength
  double detectionNm = kUnknown;          ///< the detection filter's wavelength
  std::int32_t ledSlot = -1;              ///< the LED wheel's position (1-based)
};

/// One completed step; written after its frames and table update are flushed.
struct StepRecord {
  std::uint64_t step = 0;
  std::int32_t pairIndex = -1;     ///< −1 for a dark series
  double turntableDeg = 0.0;
  std::uint64_t firstFrame = 0;    ///< its frames are [firstFrame, firstFrame + frameCount)
  std::uint32_t frameCount = 0;
  double rigTimeStartS = 0.0;
  double rigTimeEndS = 0.0;
  std::uint64_t samples = 0;       ///< table samples it added
};

/// A state change of the session (values of brrdf.v1.SessionState).
struct StateRecord {
  std::int32_t state = 0;
  double rigTimeS = 0.0;
  double unixTimeS = 0.0;
  std::string reason;              ///< ≤ 1023 bytes (longer is cut)
};

/// One fit of a geometric check the run engine makes from a step's merged image
/// (docs/calibration.md "Turntable angle", "Sphere position").
struct GeometricCheck {
  /// Light elevation / distance: a CALIBRATION plan's fits of where the light stands (one row per
  /// image, and a last row over all its angles with turntable_deg NaN).
  enum class Kind : std::uint8_t { kTurntableAngle = 0, kSpherePosition = 1, kLightElevation = 2, kLightDistance = 3 };
  enum class Verdict : std::uint8_t {
    kWithin = 0,        ///< within the tolerance by 3σ: verified
    kOff = 1,           ///< beyond it by 3σ: the engine acted (re-home, or pause)
    kInconclusive = 2,  ///< neither, or the model did not fit: the next image tries again
  };
  std::uint64_t step = 0;          ///< the step whose image it is (that step may have been dropped)
  double turntableDeg = 0.0;       ///< the commanded angle
  Kind kind = Kind::kTurntableAngle;
  Verdict verdict = Verdict::kInconclusive;
  /// Angle: where the image puts the light (β); sphere: how far the normals the config implies
  /// are turned (tilt); light elevation: the elevation; light distance: the terminator's cap
  /// angle asin(r / distance) (its error is the largest direction error the distance makes). Degrees.
  double measuredDeg = 0.0;
  double errorDeg = 0.0;           ///< angle: β − commanded; sphere: the tilt
  double sigmaDeg = 0.0;           ///< 1σ with the model's floor
  double toleranceDeg = 0.0;       ///< the rig config's
  std::uint64_t points = 0;        ///< terminator pixels, or outline points
  double fitQuality = 0.0;         ///< angle: χ²/dof; sphere: RMS outline residual, px
  double lateralOffsetPx = std::numeric_limits<double>::quiet_NaN();  ///< sphere only
  /// Sphere: along the line of sight (informative); light distance: measured − configured distance.
  double depthOffsetMm = std::numeric_limits<double>::quiet_NaN();
  double rigTimeS = 0.0;
};

/// Who changed the session and how (an audited API call): every state-changing call brrdfd
/// takes for a session, with the caller's token name, role and address, and why.
struct AuditRecord {
  double unixTimeS = 0.0;
  double rigTimeS = 0.0;
  std::string tokenName;           ///< the [auth] token's name ("" when brrdfd has no [auth])
  std::string role;                ///< observer | operator | admin
  std::string peer;                ///< gRPC's peer: ipv4:127.0.0.1:41234, unix:…
  std::string action;              ///< CreateSession, StartSession, PauseSession, ResumeSession, CancelSession
  std::string detail;              ///< the reason given, or what the call asked for (≤ 1023 bytes)
};

/// One pair's slab of the binned table (B = N³ entries each).
struct TableSlab {
  std::vector<float> mean;
  std::vector<float> variance;
  std::vector<std::uint32_t> count;
  std::vector<std::uint8_t> state;
};

struct PcaRecord {
  std::vector<double> mean;                ///< P
  std::vector<double> basis;               ///< n × P, row-major (component-major)
  std::vector<double> eigenvalues;         ///< n
  std::vector<std::int32_t> selectedPairs; ///< k rows of /pairs
};

/// What a reader (or the resuming writer) finds in a file.
struct SessionSummary {
  SessionMetadata metadata;
  int formatVersion = 0;           ///< of the file as it was opened (a writer creates version 2)
  std::vector<StepRecord> steps;
  std::vector<StateRecord> states;
  std::uint64_t frameCount = 0;
};

/// The writer. Not copyable; movable. Every append is written and flushed (H5Dflush of the
/// datasets it touched, then the file) before it returns, so a kill -9 after it returns loses
/// nothing it wrote.
class SessionWriter {
public:
  /// Creates the file (fails if it exists), writes the metadata, creates every dataset, and
  /// starts SWMR writing.
  static SessionWriter create(const std::filesystem::path& file, const SessionMetadata& metadata,
                              const CreateOptions& options = {});
  /// Re-opens a file left by a writer that died (clears the superblock's SWMR status flags,
  /// which HDF5 1.10 leaves set after a crash), drops frames beyond the last recorded step
  /// (those of a step that did not complete: they will be measured again, never duplicated),
  /// and starts SWMR writing.
  /// When the dead writer left the file's structure damaged (HDF5 1.10 SWMR files killed
  /// mid-flush can reference metadata that never reached the disk: "addr overflow"), the file
  /// is rebuilt from what still reads back (salvage()) and resumed; salvageNote() says so.
  static SessionWriter resume(const std::filesystem::path& file);
  /// Copies the readable part of `file` — metadata, states, every step whose frames all pass
  /// their checksums, decisions, notices, PCA, table — into a fresh file that replaces it; the
  /// original is kept as `<file>.damaged`. `why` is what made the in-place resume fail.
  static SessionWriter salvage(const std::filesystem::path& file, const std::string& why);
  /// Non-empty when resume() had to salvage the file: what was kept and where the damaged one is.
  [[nodiscard]] const std::string& salvageNote() const;
  /// How many frames resume() dropped: those written after the last completed step (a step a
  /// crash interrupted, measured again). 0 for a created file, and after a salvage those the
  /// salvage did not keep are in salvageNote() instead.
  [[nodiscard]] std::uint64_t framesDroppedOnResume() const;

  SessionWriter(SessionWriter&&) noexcept;
  SessionWriter& operator=(SessionWriter&&) noexcept;
  SessionWriter(const SessionWriter&) = delete;
  SessionWriter& operator=(const SessionWriter&) = delete;
  ~SessionWriter();  ///< closes the file

  /// Appends one frame (H × W Mono16, row-major) and its record; returns its index in /frames.
  std::uint64_t appendFrame(const FrameRecord& record, std::span<const std::uint16_t> pixels);
  /// Records a completed step (after its frames and table slabs).
  void appendStep(const StepRecord& record);
  /// Overwrites pair p's slab of the table.
  void writeTableSlab(std::size_t pair, const TableSlab& slab);
  void appendState(const StateRecord& record);
  void appendDecision(std::string_view text);
  /// Appends a geometric check's fit to /checks (a format 1 file resumed has none: ignored).
  void appendCheck(const GeometricCheck& check);
  void appendNotice(std::string_view text);
  /// Appends to /audit (files written before it existed have none: ignored).
  void appendAudit(const AuditRecord& record);
  void writePca(const PcaRecord& pca);

  /// Drops the frames appended after the last recorded step (a step interrupted by a pause or
  /// a fault in this process: it will be measured again). Returns how many were dropped.
  std::uint64_t discardIncompleteStep();
  /// Reads back what this writer wrote (the run engine rebuilds its state from these on resume).
  [[nodiscard]] FrameRecord frameRecord(std::uint64_t index);
  [[nodiscard]] std::vector<std::uint16_t> framePixels(std::uint64_t index);

  [[nodiscard]] const SessionSummary& summary() const;  ///< metadata + everything appended
  [[nodiscard]] const std::filesystem::path& path() const;

private:
  struct Impl;
  explicit SessionWriter(std::unique_ptr<Impl> impl);
  static SessionWriter resumeInPlace(const std::filesystem::path& file);
  std::unique_ptr<Impl> impl_;
};

/// A reader, safe while a writer appends (SWMR read): every call refreshes what it reads.
class SessionReader {
public:
  static SessionReader open(const std::filesystem::path& file);
  /// metadataReadAttempts: how often a metadata checksum failure is retried (HDF5's SWMR
  /// default is 100, with back-off, for a writer mid-flush); 1 for a file no writer will finish.
  static SessionReader open(const std::filesystem::path& file, unsigned metadataReadAttempts);
  SessionReader(SessionReader&&) noexcept;
  SessionReader& operator=(SessionReader&&) noexcept;
  ~SessionReader();

  [[nodiscard]] SessionSummary summary();
  [[nodiscard]] std::vector<FrameRecord> frameRecords();
  [[nodiscard]] std::vector<std::uint16_t> framePixels(std::uint64_t index);
  [[nodiscard]] TableSlab tableSlab(std::size_t pair);
  [[nodiscard]] std::vector<std::string> decisions();
  [[nodiscard]] std::vector<std::string> notices();
  [[nodiscard]] std::vector<GeometricCheck> checks();  ///< empty for format 1 files
  [[nodiscard]] std::vector<AuditRecord> audit();      ///< empty for files written before /audit
  [[nodiscard]] PcaRecord pca();

private:
  struct Impl;
  explicit SessionReader(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace brrdf::store

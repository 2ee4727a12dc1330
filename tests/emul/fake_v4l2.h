/* Control API of the fake V4L2 devices (tests/emul/fake_v4l2.cpp). The library interposes
 * open/open64/openat/close/ioctl/mmap/mmap64/munmap/poll: a registered node answers the V4L2
 * ioctls a capture driver built on videobuf2 answers (single-planar capture, MMAP streaming);
 * every other path and descriptor goes to libc. Link it into a test (its symbols then come before
 * libc's) or LD_PRELOAD it. */
#pragma once

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

struct fake_v4l2_device_config {
  const char* path;        /* "/dev/video2" */
  const uint32_t* formats; /* FourCCs ENUM_FMT lists, in order */
  int format_count;
  uint32_t width, height;   /* the one size the "driver" has: S_FMT sets this, whatever is asked */
  uint32_t bytesperline;    /* 0 = width * 2; larger = padded rows */
  int monotonic_timestamps; /* 1: V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC, 0: TIMESTAMP_UNKNOWN */
  uint32_t capabilities;    /* 0 = VIDEO_CAPTURE | STREAMING (+ DEVICE_CAPS) */
  uint32_t device_caps;     /* used when capabilities has V4L2_CAP_DEVICE_CAPS */
};

/* What the device saw, for tests to check the negotiation. */
struct fake_v4l2_stats {
  int present;      /* the node exists (not unplugged) */
  int opens;        /* successful open() calls on the node, ever */
  int open_handles; /* descriptors open now */
  int streaming;
  int streamons;
  uint32_t s_fmt_width, s_fmt_height, s_fmt_pixelformat; /* the last S_FMT request, as asked */
  uint32_t reqbufs_count;                                /* the last REQBUFS count asked */
  uint32_t buffers;                                      /* buffers allocated now */
  uint32_t parm_numerator, parm_denominator;             /* the last S_PARM timeperframe asked */
  int mapped;                                            /* the application's live mmaps of the buffers */
  int queued, done;                                      /* buffers waiting for a frame / filled, not dequeued */
  uint32_t dropped;                                      /* frames pushed while no buffer was queued */
};

/* 0 on success, -1 when the table is full or the path is taken. */
int fake_v4l2_add_device(const struct fake_v4l2_device_config* config);
/* Removes every device; open descriptors on them answer ENODEV. */
void fake_v4l2_clear(void);
/* A frame arrives: width*height packed 16-bit pixels laid into the first queued buffer with the
 * device's bytesperline (padding bytes are 0xA5), stamped `timestamp_ns` (kept at microseconds,
 * like a timeval). 1 delivered, 0 dropped (no buffer queued), -1 not streaming or no device. */
int fake_v4l2_push_frame(const char* path, const uint16_t* pixels, int64_t timestamp_ns);
/* The next frame is marked V4L2_BUF_FLAG_ERROR. */
int fake_v4l2_corrupt_next(const char* path);
/* The next frame comes with only `bytesused` bytes (a frame of the wrong size). */
int fake_v4l2_short_next(const char* path, uint32_t bytesused);
/* The node vanishes: open descriptors answer ENODEV (poll: POLLERR | POLLHUP, waking a waiter),
 * open() ENOENT. */
int fake_v4l2_unplug(const char* path);
/* The device comes back, as a new device, on `new_path` (NULL: the same node). */
int fake_v4l2_replug(const char* path, const char* new_path);
int fake_v4l2_get_stats(const char* path, struct fake_v4l2_stats* out);

#ifdef __cplusplus
}
#endif

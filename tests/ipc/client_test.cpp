// The client connection against a scripted server on a real Unix socket: replies that come out of
// order, events in between, an error instead of a welcome, a framing error, EOF.
#include "boomdamp/ipc/client.hpp"

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdlib>
#include <functional>
#include <string>
#include <thread>

#include "boomdamp/ipc/protocol.hpp"

namespace ipc = boomdamp::ipc;
using nlohmann::json;

namespace {

// Listens on a fresh socket path; serve() runs `script` with the accepted fd on a thread.
class ScriptedServer {
 public:
  ScriptedServer() {
    char tmpl[] = "/tmp/boomdamp-client-test-XXXXXX";
    dir_ = ::mkdtemp(tmpl);
    path_ = dir_ + "/s.sock";
    fd_ = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strcpy(a.sun_path, path_.c_str());
    EXPECT_EQ(::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    EXPECT_EQ(::listen(fd_, 4), 0);
  }
  ~ScriptedServer() {
    if (t_.joinable()) t_.join();
    ::close(fd_);
    ::unlink(path_.c_str());
    ::rmdir(dir_.c_str());
  }
  void serve(std::function<void(int)> script) {
    t_ = std::thread([this, script] {
      const int c = ::accept(fd_, nullptr, nullptr);
      script(c);
      ::close(c);
    });
  }
  const std::string& path() const { return path_; }

  // One decoder per connection: two messages may arrive in one read.
  static json read_message(int fd) {
    static thread_local ipc::FrameDecoder d;
    static thread_local int last_fd = -1;
    if (fd != last_fd) d = ipc::FrameDecoder(), last_fd = fd;
    char buf[4096];
    for (;;) {
      auto r = d.next();
      if (r.status == ipc::FrameDecoder::Status::kMessage) return r.message;
      const ssize_t n = ::read(fd, buf, sizeof buf);
      if (n <= 0) return nullptr;
      d.feed(buf, static_cast<std::size_t>(n));
    }
  }
  static void write_all(int fd, const std::string& s) {
    ASSERT_EQ(::write(fd, s.data(), s.size()), static_cast<ssize_t>(s.size()));
  }

 private:
  std::string dir_, path_;
  int fd_ = -1;
  std::thread t_;
};

json welcome() {
  return {{"v", 1},
          {"type", "welcome"},
          {"role", "operator"},
          {"daemon_version", "t"},
          {"params", json::array()}};
}

}  // namespace

TEST(Client, RepliesOutOfOrderAreMatchedByIdAndOthersQueued) {
  ScriptedServer s;
  s.serve([](int fd) {
    ScriptedServer::read_message(fd);  // hello
    ScriptedServer::write_all(fd, ipc::encode_frame(welcome()));
    const json a = ScriptedServer::read_message(fd);
    const json b = ScriptedServer::read_message(fd);
    // An event, then b's reply, then a's.
    std::string out =
        ipc::encode_frame(json{{"v", 1}, {"type", "event"}, {"kind", "state_changed"}});
    out += ipc::encode_frame(ipc::make_reply(b["id"], {{"which", "b"}}));
    out += ipc::encode_frame(ipc::make_reply(a["id"], {{"which", "a"}}));
    ScriptedServer::write_all(fd, out);
    ScriptedServer::read_message(fd);  // until the client closes
  });
  auto c = ipc::Connection::connect_unix(s.path());
  EXPECT_EQ(c.hello("test", "1")["role"], "operator");
  const std::int64_t a = c.send_command("status");
  const json rb = c.command("status");  // id a + 1, answered first
  EXPECT_EQ(rb["which"], "b");
  auto m1 = c.wait_message(1000);
  ASSERT_TRUE(m1);
  EXPECT_EQ((*m1)["type"], "event");
  auto m2 = c.wait_message(1000);
  ASSERT_TRUE(m2);
  EXPECT_EQ((*m2)["id"], a);
  EXPECT_EQ((*m2)["which"], "a");
}

TEST(Client, ErrorInsteadOfWelcomeIsReportedWithTheDaemonsText) {
  ScriptedServer s;
  s.serve([](int fd) {
    ScriptedServer::read_message(fd);
    ScriptedServer::write_all(
        fd, ipc::encode_frame(ipc::make_error(
                "version", "protocol version 2 not supported; this daemon speaks version 1")));
  });
  auto c = ipc::Connection::connect_unix(s.path());
  try {
    c.hello("test", "1");
    FAIL() << "no exception";
  } catch (const ipc::ProtocolError& e) {
    EXPECT_NE(std::string(e.what()).find("this daemon speaks version 1"), std::string::npos)
        << e.what();
  }
}

TEST(Client, BadLengthFromTheDaemonIsAProtocolError) {
  ScriptedServer s;
  s.serve([](int fd) {
    ScriptedServer::read_message(fd);
    ScriptedServer::write_all(fd, std::string("\xff\xff\xff\x7f", 4));
    ScriptedServer::read_message(fd);
  });
  auto c = ipc::Connection::connect_unix(s.path());
  EXPECT_THROW(c.hello("test", "1"), ipc::ProtocolError);
}

TEST(Client, EofWhileWaitingForAReply) {
  ScriptedServer s;
  s.serve([](int fd) {
    ScriptedServer::read_message(fd);
    ScriptedServer::write_all(fd, ipc::encode_frame(welcome()));
    ScriptedServer::read_message(fd);
  });
  auto c = ipc::Connection::connect_unix(s.path());
  c.hello("test", "1");
  EXPECT_THROW(c.command("status", json::object(), 2000), ipc::ProtocolError);
}

TEST(Client, ConnectFailureNamesThePath) {
  try {
    ipc::Connection::connect_unix("/nonexistent/boomdampd.sock");
    FAIL();
  } catch (const ipc::ProtocolError& e) {
    EXPECT_EQ(std::string(e.what()),
              "cannot connect to /nonexistent/boomdampd.sock: No such file or directory");
  }
}

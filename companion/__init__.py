"""The companion-computer process: camera in, detector + SORT + PID, MAVSDK offboard out. Never imports sitl."""

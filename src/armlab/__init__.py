"""armlab"""
